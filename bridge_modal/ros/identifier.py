"""ROS 2 node ``bridge_modal_identifier`` (executable ``modal_identifier``): measured
frequencies from accelerometers, window by window.

A thin adapter: Imu messages → :class:`bridge_modal.oma.windowing.WindowAssembler` →
:class:`bridge_modal.monitoring.identifier.WindowIdentifier` (in a worker thread, off the
executor) → messages. With ``bridge.*`` set (the monitor's own parameters, so one ``/**``
params file serves both nodes) the identification is model-guided and each mode names its
bare-mode counterpart (``bare_mode``, ``mac``).

Topics (relative names; one node per bridge):

* in  ``sensors/<name>/imu`` sensor_msgs/Imu, one per entry of ``sensors``, best effort (which
  also hears reliable publishers) with two seconds of samples queued, so an executor that
  falls behind for a moment loses nothing; ``linear_acceleration.z`` is used, its
  mean removed per window (so gravity in it does no harm); header.stamp is the sample time.
* out ``modal/measured_frequencies`` std_msgs/Float64MultiArray — the identified frequencies of
  each window, Hz, ascending (what ``modal_monitor`` reads).
* out ``modal/identified_modes`` diagnostic_msgs/DiagnosticArray — the window (start, end) and,
  per mode, frequency, its standard deviation (or why it has none), damping, MPC and, with a
  model, its bare mode and MAC (``io/identified.py``); reliable and transient local with the
  last 20 windows, for a late joiner.
* out ``/diagnostics`` — the identifier's own status: WARN naming a sensor that is silent, off
  rate, gappy or not finite; ERROR when a window could not be identified.
"""

from __future__ import annotations

import math
import threading
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from bridge_modal.errors import BridgeModalError
from bridge_modal.io.bag import imu_sample
from bridge_modal.levels import Level
from bridge_modal.interface import (DIAGNOSTICS, IDENTIFIED, IDENTIFIER_NODE,
                                    IDENTIFIER_PARAMETERS, MEASURED, POSITIONS, VEHICLE_PARAMETERS,
                                    imu_topic)
from bridge_modal.monitoring.identifier import (READ_ONLY, DeckOccupancy, IdentifierSettings,
                                                WindowIdentifier)
from bridge_modal.oma.windowing import NS, Window
from bridge_modal.ros.messages import PARAMETER_TYPES, status_message

NODE_NAME = IDENTIFIER_NODE
#: The identified windows a late-joining monitor gets on arrival.
IDENTIFIED_HISTORY = 20
IDENTIFIED_QOS = QoSProfile(depth=IDENTIFIED_HISTORY, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: (name, type, default, description) of each parameter, from the interface table.
PARAMETERS = tuple((p.name, PARAMETER_TYPES[p.kind], p.default,
                    p.text + (" (set at start)" if p.read_only else ""))
                   for p in IDENTIFIER_PARAMETERS)


class ModalIdentifier(Node):
    """The ``bridge_modal_identifier`` node (BridgeModalError if its parameters are invalid)."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        for name, ptype, default, text in PARAMETERS:
            # A parameter with no default (the bridge) is declared by its type: not set.
            self.declare_parameter(name, ptype if default is None else default,
                                   ParameterDescriptor(description=text, type=ptype.value,
                                                       read_only=name in READ_ONLY))
        self._settings = IdentifierSettings(self._values())
        # The bare model's guide, solved once (the bridge is read-only).
        self._identifier = WindowIdentifier(self._settings)
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._assembler = self._settings.assembler()
        self._queue: list[Window] = []
        self._status = (Level.OK, "waiting for the first window")
        self._windows = 0
        self._running = True
        self.add_on_set_parameters_callback(self._on_set_parameters)
        qos = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                         history=HistoryPolicy.KEEP_LAST,
                         depth=max(50, int(2 * self._settings.sample_rate_hz)))
        # Raw: at 1000 messages a second, decoding whole Imu messages (three covariance arrays
        # each) is most of the node's CPU; the stamp and z are read from the CDR bytes.
        for name in self._settings.sensors:
            self.create_subscription(Imu, imu_topic(name),
                                     lambda data, n=name: self._on_imu_cdr(n, data), qos,
                                     raw=True)
        # Traffic-aware identification: when the deck was empty (with a bridge to say where
        # the deck is). Positions as the monitor hears them (best effort hears both kinds of
        # publisher); wheelbases from the announcements, latched or not.
        self._occupancy = DeckOccupancy(keep_s=4 * self._settings.window_s + 60.0)
        self._wheelbase: dict[str, float] = {}
        if self._settings.bridge is not None:
            self.create_subscription(JointState, POSITIONS,
                                     self._on_positions,
                                     QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                                                history=HistoryPolicy.KEEP_LAST, depth=100))
            for durability in (DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE):
                self.create_subscription(
                    DiagnosticArray, VEHICLE_PARAMETERS, self._on_parameters,
                    QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=durability,
                               history=HistoryPolicy.KEEP_LAST, depth=5000))
        self._pub_f = self.create_publisher(Float64MultiArray, MEASURED, 10)
        # One precious message per window: reliable, and latched for the last IDENTIFIED_HISTORY
        # windows, so a monitor that (re)starts late still gets them.
        self._pub_modes = self.create_publisher(DiagnosticArray, IDENTIFIED,
                                                IDENTIFIED_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self.create_timer(1.0, self._publish_status)
        self._thread = threading.Thread(target=self._work, name="bridge_modal_oma", daemon=True)
        self._thread.start()
        r = self.resolve_topic_name
        self.get_logger().info(
            "listening to " + ", ".join(r(imu_topic(n)) for n in self._settings.sensors)
            + (f", {r(POSITIONS)} and {r(VEHICLE_PARAMETERS)} "
               "(traffic-aware)" if self._settings.bridge is not None and
               self._settings.traffic_aware else "")
            + f"; publishing {r(MEASURED)}, "
              f"{r(IDENTIFIED)} and /diagnostics")

    def _values(self, override: dict | None = None) -> dict:
        vals = {}
        for name, *_ in PARAMETERS:
            try:
                vals[name] = self.get_parameter(name).value
            except ParameterUninitializedException:
                vals[name] = None               # the bridge, when no model is given
        vals.update(override or {})
        return vals

    def _on_set_parameters(self, params) -> SetParametersResult:
        try:
            new = IdentifierSettings(self._values({p.name: p.value for p in params}))
            ident = WindowIdentifier(new)       # the bare solve: milliseconds
        except BridgeModalError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        with self._lock:
            self._settings, self._identifier = new, ident
            self._assembler = new.assembler()      # windows restart with new rules
        return SetParametersResult(successful=True)

    def _on_positions(self, msg: JointState) -> None:
        stamp = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
        deck = sum(self._settings.bridge.spans)
        with self._lock:
            wb, default = self._wheelbase, self._settings.vehicle_length_m
            try:
                on = any(x + wb.get(n, default) >= 0.0 and x <= deck
                         for n, x in zip(msg.name, msg.position))
            except TypeError:
                on = True                    # unreadable: the deck is not known to be empty
            self._occupancy.add(stamp, on or len(msg.name) != len(msg.position))

    def _on_parameters(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            for kv in st.values:
                if kv.key == "wheelbase":
                    try:
                        wb = float(kv.value)
                    except ValueError:
                        continue
                    if math.isfinite(wb) and 0.0 < wb <= 100.0:
                        with self._lock:
                            self._wheelbase[st.name] = wb

    def _on_imu_cdr(self, name: str, data: bytes) -> None:
        sample = imu_sample(data)
        if sample is not None:
            self._on_sample(name, *sample)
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
                    self._status = (Level.WARN, "identification falling behind: a window was dropped")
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
                ident = self._identifier
                occupied = (self._occupancy.mask(w.start_ns, self._settings.sample_rate_hz,
                                                 w.acc.shape[0])
                            if self._settings.traffic_aware and self._settings.bridge is not None
                            else None)
            try:
                result = ident.identify(w, self.get_fully_qualified_name(), occupied)
            except Exception as exc:  # noqa: BLE001 - a bad window must not stop the node
                with self._lock:
                    self._status = (Level.ERROR, f"window ending {w.end_ns} not identified: {exc}")
                self._publish_status()
                continue
            modes = result.modes
            arr = DiagnosticArray()
            arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(w.end_ns, NS)
            for st in result.statuses:
                arr.status.append(status_message(st))
            with self._lock:
                self._windows += 1
                self._status = ((Level.WARN, "; ".join(w.problems)) if w.problems else
                                (Level.OK, f"window {self._windows}: {len(modes)} mode(s)"))
            if self._running and self.context.ok():
                self._pub_modes.publish(arr)
                self._pub_f.publish(Float64MultiArray(data=[m.frequency_hz for m in modes]))
            self._publish_status()

    def _publish_status(self) -> None:
        with self._lock:
            level, text = self._status
            skipped = list(self._assembler.skipped[-3:])
            nxt = self._assembler.next_end_ns
        # Named as diagnostic_updater names a task; the full name keeps it apart on the graph.
        st = {"level": max(level, 1 if skipped else 0),
              "name": f"{self.get_name()}: identifier", "message": text,
              "hardware_id": self._settings.bridge_id or self.get_fully_qualified_name(),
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
