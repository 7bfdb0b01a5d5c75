"""ROS 2 node ``bridge_modal_identifier`` (executable ``modal_identifier``): measured
frequencies from accelerometers, window by window.

A thin adapter: Imu messages → :class:`bridge_modal.oma.windowing.WindowAssembler` →
:func:`bridge_modal.oma.identify` (in a worker thread, off the executor) → messages.

Topics (relative names; one node per bridge):

* in  ``sensors/<name>/imu`` sensor_msgs/Imu, one per entry of ``sensors``, best effort (which
  also hears reliable publishers) with two seconds of samples queued, so an executor that
  falls behind for a moment loses nothing; ``linear_acceleration.z`` is used, its
  mean removed per window (so gravity in it does no harm); header.stamp is the sample time.
* out ``modal/measured_frequencies`` std_msgs/Float64MultiArray — the identified frequencies of
  each window, Hz, ascending (what ``modal_monitor`` reads).
* out ``modal/identified_modes`` diagnostic_msgs/DiagnosticArray — the window (start, end) and,
  per mode, frequency, its standard deviation, damping, MPC (``io/identified.py``).
* out ``/diagnostics`` — the identifier's own status: WARN naming a sensor that is silent, off
  rate, gappy or not finite; ERROR when a window could not be identified.
"""

from __future__ import annotations

import struct
import threading
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64MultiArray

from bridge_modal.errors import BridgeModalError
from bridge_modal.io.identified import identified_statuses
from bridge_modal.oma import excitation_profile, identify
from bridge_modal.oma.excitation import BLOCK_S as EXCITATION_BLOCK_S
from bridge_modal.oma.windowing import NS, Window, WindowAssembler
from bridge_modal.ros.messages import status_message

NODE_NAME = "bridge_modal_identifier"
PARAMETERS = (
    ("sensors", Parameter.Type.STRING_ARRAY, ["a1"],
     "accelerometer names: topic sensors/<name>/imu each (set at start)"),
    ("sensor_positions_m", Parameter.Type.DOUBLE_ARRAY, [0.0],
     "x of each sensor along the deck, m (reported; set at start)"),
    ("sample_rate_hz", Parameter.Type.DOUBLE, 100.0, "the sensors' sample rate, Hz"),
    ("window_s", Parameter.Type.DOUBLE, 600.0, "identification window, s"),
    ("window_overlap", Parameter.Type.DOUBLE, 0.5, "overlap of consecutive windows, 0…0.95"),
    ("f_min_hz", Parameter.Type.DOUBLE, 0.5, "lowest frequency identified, Hz"),
    ("f_max_hz", Parameter.Type.DOUBLE, 20.0, "highest frequency identified, Hz"),
    ("max_order", Parameter.Type.INTEGER, 60, "highest SSI model order"),
    ("silence_timeout_s", Parameter.Type.DOUBLE, 10.0,
     "a sensor this far behind the others is left out of a window, s"),
)
READ_ONLY = ("sensors", "sensor_positions_m")
_STAMP = struct.Struct("<iI")
_DOUBLE = struct.Struct("<d")


class Settings:
    """Validated identifier parameters (BridgeModalError naming the parameter and value)."""

    def __init__(self, v: dict):
        self.sensors = list(v["sensors"])
        if not self.sensors or len(set(self.sensors)) != len(self.sensors) or not all(
                s and all(c.isalnum() or c == "_" for c in s) for s in self.sensors):
            raise BridgeModalError(f"sensors: expected distinct names of letters, digits and _, "
                                   f"got {self.sensors!r}")
        self.positions = list(v["sensor_positions_m"])
        if len(self.positions) != len(self.sensors):
            raise BridgeModalError(f"sensor_positions_m: expected {len(self.sensors)} values "
                                   f"(one per sensor), got {len(self.positions)}")

        def pos(name: str, hi: float = float("inf")) -> float:
            x = float(v[name])
            if not 0 < x <= hi:
                raise BridgeModalError(f"{name}: must lie in (0, {hi:g}], got {v[name]!r}")
            return x

        self.fs = pos("sample_rate_hz", 1e5)
        self.window_s = pos("window_s", 86400.0)
        self.overlap = float(v["window_overlap"])
        if not 0.0 <= self.overlap <= 0.95:
            raise BridgeModalError(f"window_overlap: must lie in [0, 0.95], got "
                                   f"{v['window_overlap']!r}")
        self.f_min = pos("f_min_hz")
        self.f_max = pos("f_max_hz", 0.5 * self.fs)
        if self.f_min >= self.f_max:
            raise BridgeModalError(f"f_min_hz: must be below f_max_hz {self.f_max:g}, got "
                                   f"{self.f_min:g}")
        if self.window_s * self.fs < 200:
            raise BridgeModalError(f"window_s: {self.window_s:g} s holds fewer than 200 samples "
                                   f"at {self.fs:g} Hz")
        self.max_order = int(v["max_order"])
        if not 2 <= self.max_order <= 400:
            raise BridgeModalError(f"max_order: must lie in 2…400, got {v['max_order']!r}")
        self.silence_s = pos("silence_timeout_s")


class ModalIdentifier(Node):
    """The ``bridge_modal_identifier`` node (BridgeModalError if its parameters are invalid)."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        for name, ptype, default, text in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(
                description=text, type=ptype.value, read_only=name in READ_ONLY))
        self._settings = Settings(self._values())
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._assembler = self._new_assembler(self._settings)
        self._queue: list[Window] = []
        self._status = (0, "waiting for the first window")
        self._windows = 0
        self._running = True
        self.add_on_set_parameters_callback(self._on_set_parameters)
        qos = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                         history=HistoryPolicy.KEEP_LAST,
                         depth=max(50, int(2 * self._settings.fs)))
        # Raw: at 1000 messages a second, decoding whole Imu messages (three covariance arrays
        # each) is most of the node's CPU; the stamp and z are read from the CDR bytes.
        for name in self._settings.sensors:
            self.create_subscription(Imu, f"sensors/{name}/imu",
                                     lambda data, n=name: self._on_imu_cdr(n, data), qos,
                                     raw=True)
        self._pub_f = self.create_publisher(Float64MultiArray, "modal/measured_frequencies", 10)
        self._pub_modes = self.create_publisher(DiagnosticArray, "modal/identified_modes", 10)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(1.0, self._publish_status)
        self._thread = threading.Thread(target=self._work, name="bridge_modal_oma", daemon=True)
        self._thread.start()

    def _values(self, override: dict | None = None) -> dict:
        vals = {name: self.get_parameter(name).value for name, *_ in PARAMETERS}
        vals.update(override or {})
        return vals

    @staticmethod
    def _new_assembler(s: Settings) -> WindowAssembler:
        return WindowAssembler(s.sensors, s.fs, s.window_s, s.window_s * (1 - s.overlap),
                               silence_s=s.silence_s)

    def _on_set_parameters(self, params) -> SetParametersResult:
        try:
            new = Settings(self._values({p.name: p.value for p in params}))
        except BridgeModalError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        with self._lock:
            self._settings = new
            self._assembler = self._new_assembler(new)      # windows restart with new rules
        return SetParametersResult(successful=True)

    def _on_imu_cdr(self, name: str, data: bytes) -> None:
        # CDR: 4-byte encapsulation (0x0001 little endian), header.stamp (int32 sec, uint32
        # nanosec), ...; the message ends with linear_acceleration (3 doubles) and its
        # covariance (9 doubles), so z is 80 bytes from the end.
        if len(data) >= 92 and data[1] == 1:
            sec, nsec = _STAMP.unpack_from(data, 4)
            (z,) = _DOUBLE.unpack_from(data, len(data) - 80)
            self._on_sample(name, sec * NS + nsec, z)
        else:
            msg = deserialize_message(data, Imu)
            self._on_sample(name, msg.header.stamp.sec * NS + msg.header.stamp.nanosec,
                            msg.linear_acceleration.z)

    def _on_sample(self, name: str, t: int, z: float) -> None:
        with self._lock:
            asm = self._assembler
            asm.add(name, t, z)
            end = asm.next_end_ns
            if end is None or t < end:
                return                       # the hot path: one sample, no window due
            ready = asm.ready()
            if ready:
                if self._queue:
                    self._status = (1, "identification falling behind: a window was dropped")
                self._queue = ready[-1:]
                self._wake.notify()

    def _work(self) -> None:
        while True:
            with self._wake:
                while self._running and not self._queue:
                    self._wake.wait(timeout=0.5)
                if not self._running:
                    return
                w = self._queue.pop(0)
                s = self._settings
            try:
                modes = identify(w.acc, s.fs, f_min_hz=s.f_min, f_max_hz=s.f_max,
                                 max_order=s.max_order)
                # How hard the deck rang, second by second: the monitor weights its
                # prediction by it (see oma/excitation.py).
                profile = excitation_profile(w.acc, s.fs, f_min_hz=s.f_min,
                                             f_max_hz=s.f_max)
            except Exception as exc:  # noqa: BLE001 - a bad window must not stop the node
                with self._lock:
                    self._status = (2, f"window ending {w.end_ns} not identified: {exc}")
                self._publish_status()
                continue
            prefix = self.get_fully_qualified_name()
            arr = DiagnosticArray()
            arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(w.end_ns, NS)
            pos = dict(zip(s.sensors, s.positions))
            for st in identified_statuses(prefix, w.start_ns, w.end_ns, modes, w.sensors, s.fs,
                                          w.problems, [pos[n] for n in w.sensors],
                                          profile, EXCITATION_BLOCK_S):
                arr.status.append(status_message(st))
            with self._lock:
                self._windows += 1
                self._status = ((1, "; ".join(w.problems)) if w.problems else
                                (0, f"window {self._windows}: {len(modes)} mode(s)"))
            if self._running and self.context.ok():
                self._pub_modes.publish(arr)
                self._pub_f.publish(Float64MultiArray(data=[m.frequency_hz for m in modes]))
            self._publish_status()

    def _publish_status(self) -> None:
        with self._lock:
            level, text = self._status
            skipped = list(self._assembler.skipped[-3:])
            nxt = self._assembler.next_end_ns
        prefix = self.get_fully_qualified_name()
        st = {"level": max(level, 1 if skipped else 0), "name": f"{prefix}: identifier",
              "message": text, "hardware_id": prefix,
              "values": [{"key": "windows", "value": str(self._windows)},
                         {"key": "next_window_end_ns", "value": "" if nxt is None else str(nxt)},
                         {"key": "skipped_windows", "value": " | ".join(skipped)}]}
        arr = DiagnosticArray(status=[status_message(st)])
        arr.header.stamp = self.get_clock().now().to_msg()
        if self._running and self.context.ok():
            try:
                self._pub_diag.publish(arr)
            except Exception:  # noqa: BLE001 - the context may go down between check and call
                if self.context.ok():
                    raise

    def destroy_node(self) -> None:
        with self._wake:
            self._running = False
            self._wake.notify_all()
        self._thread.join(timeout=10.0)
        super().destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``modal_identifier``: exit 0 on SIGINT/SIGTERM/SIGHUP, 1 on invalid
    parameters."""
    from bridge_modal.ros.runner import run_node, usage
    return run_node("modal_identifier", ModalIdentifier, argv,
                    usage("modal_identifier", __doc__, PARAMETERS))


if __name__ == "__main__":
    raise SystemExit(main())
