"""A twin run as a rosbag2-style MCAP bag the node stack can play.

Topics (QoS as the publishers of a real installation offer them):

* ``/sensors/<name>/imu`` — ``sensor_msgs/msg/Imu`` per accelerometer, one message per sample,
  sensor-data QoS (best effort, depth 5) as accelerometer drivers publish. As REP 145 asks of
  an accelerometer, ``linear_acceleration.z`` is the specific force: the deck's vertical
  acceleration plus g (when the run has gravity). x and y are 0; there is no orientation or
  angular velocity (their covariances' first element is −1); the acceleration covariance is the
  sensor noise variance (0: unknown).
* ``/environment/temperature`` — ``sensor_msgs/msg/Temperature`` at ``temperature_rate_hz``.
* ``/traffic/vehicle_positions`` and ``/traffic/vehicle_parameters`` — what a traffic-sensing
  system reports, in the node's conventions (``io/bag.py: TOPICS``): every vehicle within
  ``TRAFFIC_MARGIN_M`` of the deck, at ``traffic_rate_hz``; each vehicle's parameters once, when
  it first appears, as explicit keys in the deck frame.

The bag's metadata record ``bridge_modal`` says that it was simulated by the twin, and holds
the run (JSON) so the bag describes itself. Imu messages are written from a per-sensor CDR
template made by the same encoder as every other message, with the stamp and the acceleration
patched in at the offsets that encoder put them (a test decodes them with independent readers).
"""

from __future__ import annotations

import json
import os
import struct
from typing import Callable

import numpy as np

from bridge_modal import interface
from bridge_modal.io.bag import PARAMETERS_QOS, QoS, BagWriter
from bridge_modal.levels import Level
from bridge_modal.twin.run import TwinRun
from bridge_modal.twin.simulate import TwinResponse
from bridge_modal.twin.vbi import GRAVITY_M_S2

#: 2026-06-01 08:00:00 UTC, the bundled bags' start (ns since the epoch).
DEFAULT_START_NS = 1_780_300_800 * 10**9
#: Vehicles within this distance of the deck are reported (m), as ``traffic.layout``.
TRAFFIC_MARGIN_M = 5.0
SENSOR_QOS = QoS(reliability="best_effort", depth=5)
IMU = "sensor_msgs/msg/Imu"
TEMPERATURE = "sensor_msgs/msg/Temperature"


def imu_topic(name: str) -> str:
    """The topic of accelerometer ``name`` (absolute, as recorded)."""
    return "/" + interface.imu_topic(name)


def _stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}


class _ImuTemplate:
    """CDR bytes of one sensor's Imu message with the stamp and z-acceleration patchable."""

    _SEC, _NSEC, _Z = 0x5EC0_5EC0, 0x0AB5_CDEF, 1.234567890123e-7

    def __init__(self, writer: BagWriter, frame_id: str, variance: float):
        cov = [variance, 0.0, 0.0, 0.0, variance, 0.0, 0.0, 0.0, variance]
        msg = {"header": {"stamp": {"sec": self._SEC, "nanosec": self._NSEC},
                          "frame_id": frame_id},
               "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0},
               "orientation_covariance": [-1.0] + [0.0] * 8,
               "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
               "angular_velocity_covariance": [-1.0] + [0.0] * 8,
               "linear_acceleration": {"x": 0.0, "y": 0.0, "z": self._Z},
               "linear_acceleration_covariance": cov}
        self.data = bytearray(writer.encode(IMU, msg))
        self.little = self.data[1] == 1      # CDR encapsulation: 0x0001 is little endian
        e = "<" if self.little else ">"
        self._fmt_u, self._fmt_d = e + "I", e + "d"
        self.sec_at = self._find(struct.pack(self._fmt_u, self._SEC))
        self.nsec_at = self._find(struct.pack(self._fmt_u, self._NSEC))
        self.z_at = self._find(struct.pack(self._fmt_d, self._Z))

    def _find(self, pattern: bytes) -> int:
        at = self.data.find(pattern)
        if at < 0 or self.data.find(pattern, at + 1) >= 0:
            raise RuntimeError("Imu template: a patch field is not unique in the CDR bytes")
        return at

    def message(self, t_ns: int, z: float) -> bytes:
        """The CDR bytes with stamp ``t_ns`` and ``linear_acceleration.z`` = ``z``."""
        struct.pack_into(self._fmt_u, self.data, self.sec_at, t_ns // 10**9)
        struct.pack_into(self._fmt_u, self.data, self.nsec_at, t_ns % 10**9)
        struct.pack_into(self._fmt_d, self.data, self.z_at, z)
        return bytes(self.data)


def run_metadata(run: TwinRun, resp: TwinResponse, source: str) -> dict[str, str]:
    """The ``bridge_modal`` metadata record of a twin bag."""
    return {
        "synthetic": "true",
        "simulated_by": "bridge_modal twin (time-domain vehicle-bridge interaction, Newmark)",
        "source": source,
        "duration_s": repr(run.duration_s),
        "sample_rate_hz": repr(run.sample_rate_hz),
        "time_step_s": repr(resp.time_step_s),
        "seed": str(run.seed),
        "sensors": json.dumps({s.name: s.x_m for s in run.sensors}),
        "bridge": json.dumps({"spans": list(run.bridge.spans),
                              "flexural_rigidity": list(run.bridge.flexural_rigidity),
                              "mass_per_length": list(run.bridge.mass_per_length)}),
        "damage": json.dumps([{"span": d.span, "x0_m": d.x0_m, "x1_m": d.x1_m, "loss": d.loss,
                               "start_s": d.start_s, "end_s": d.end_s} for d in run.damage]),
        "roughness": run.roughness,
        "description": run.description,
    }


def write_twin_bag(path: str | os.PathLike, run: TwinRun, resp: TwinResponse, *,
                   source: str = "", start_ns: int = DEFAULT_START_NS,
                   traffic_rate_hz: float = 10.0, temperature_rate_hz: float = 1.0,
                   progress: Callable[[int, int], None] | None = None) -> int:
    """Write ``resp`` (of ``run``) to ``path``; returns the number of messages. Times are
    ``start_ns`` + the run's time (ns since the epoch)."""
    n, k = resp.acceleration_m_s2.shape
    fs = run.sample_rate_hz
    g = GRAVITY_M_S2 if run.gravity else 0.0
    var = (run.noise.acceleration_m_s2_per_sqrt_hz ** 2) * fs / 2.0
    t_ns = start_ns + np.round(resp.t_s * 1e9).astype(np.int64)
    deck = run.deck_length_m
    every_traffic = max(1, int(round(fs / traffic_rate_hz)))
    every_temp = max(1, int(round(fs / temperature_rate_hz)))
    x_traffic = resp.vehicle_x_m(resp.t_s[::every_traffic])    # only where it is reported
    wb = np.array([v.vehicle.wheelbase for v in resp.vehicles])
    announced: set[str] = set()
    with BagWriter(path, metadata={"bridge_modal": run_metadata(run, resp, source)}) as w:
        topics = [imu_topic(s) for s in resp.sensor_names]
        for topic in topics:
            w.add_topic(topic, IMU, SENSOR_QOS)
        w.add_topic("/" + interface.TEMPERATURE, TEMPERATURE, QoS())
        w.add_topic("/" + interface.POSITIONS, "sensor_msgs/msg/JointState", QoS())
        w.add_topic("/" + interface.VEHICLE_PARAMETERS, "diagnostic_msgs/msg/DiagnosticArray",
                    PARAMETERS_QOS)
        templates = [_ImuTemplate(w, s, var) for s in resp.sensor_names]
        acc = resp.acceleration_m_s2 + g
        for i in range(n):
            ti = int(t_ns[i])
            if i % every_traffic == 0:
                x = x_traffic[i // every_traffic]
                on = np.flatnonzero((x + wb >= -TRAFFIC_MARGIN_M)
                                    & (x <= deck + TRAFFIC_MARGIN_M))
                new = [j for j in on if resp.vehicles[j].id not in announced]
                if new:
                    status = []
                    for j in new:
                        tv = resp.vehicles[j]
                        announced.add(tv.id)
                        status.append({"level": Level.OK, "name": tv.id,
                                       "message": tv.vehicle_class or "explicit",
                                       "hardware_id": "bridge_modal-twin",
                                       "values": [{"key": key, "value": repr(float(val))}
                                                  for key, val in tv.vehicle.parameters().items()]})
                    w.write("/" + interface.VEHICLE_PARAMETERS,
                            {"header": {"stamp": _stamp(ti), "frame_id": ""}, "status": status},
                            ti)
                w.write("/" + interface.POSITIONS, {
                    "header": {"stamp": _stamp(ti), "frame_id": "deck"},
                    "name": [resp.vehicles[j].id for j in on],
                    "position": [float(x[j]) for j in on],
                    "velocity": [float(resp.vehicles[j].speed_m_s) for j in on],
                    "effort": []}, ti)
            if i % every_temp == 0:
                w.write("/" + interface.TEMPERATURE, {
                    "header": {"stamp": _stamp(ti), "frame_id": "deck"},
                    "temperature": float(resp.temperature_c[i]), "variance": 0.0}, ti)
            for c in range(k):
                w.write_cdr(topics[c], templates[c].message(ti, float(acc[i, c])), ti)
            if progress is not None and (i % 2000 == 0 or i == n - 1):
                progress(i + 1, n)
        return w.message_count
