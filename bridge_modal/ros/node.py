"""ROS 2 node ``bridge_modal_monitor`` (executable ``modal_monitor``): predicted loaded
frequencies on live traffic, compared with measured ones.

A thin adapter: messages → :mod:`bridge_modal.monitoring` → messages. Subscriptions only parse,
validate and store; a solver thread takes the newest layout (bursts coalesce, stale layouts are
never queued), solves it at most ``max_solve_rate_hz`` times a second, warm-started, and
publishes. Bad input is dropped with a throttled log line and a diagnostics status naming the
problem; the last good prediction stays.

Topics (relative names, so namespaces and remaps work; one node per bridge):

* in  ``traffic/vehicle_positions``  sensor_msgs/JointState — name[i] vehicle id, position[i]
  x of wheel 1 (m), header.stamp the layout time; each message is the whole layout.
* in  ``traffic/vehicle_parameters`` diagnostic_msgs/DiagnosticArray (reliable, transient
  local) — one status per vehicle, name = id, values = scenario keys (SI decimal strings)
  and/or ``class``.
* in  ``modal/measured_frequencies`` std_msgs/Float64MultiArray — Hz, ascending.
* out ``modal/predicted_frequencies`` std_msgs/Float64MultiArray — the ``modes`` lowest
  bridge-dominated loaded frequencies, Hz, ascending.
* out ``/diagnostics`` diagnostic_msgs/DiagnosticArray — solver status and one status per mode.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from typing import Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from bridge_modal.core.model import Bridge
from bridge_modal.errors import BridgeModalError
from bridge_modal.io.scenario import load_vehicle_classes
from bridge_modal.monitoring import (ModeStatus, Prediction, Predictor, TrafficState, compare,
                                     validate_measured)

NODE_NAME = "bridge_modal_monitor"
_LEVEL = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN,
          "ERROR": DiagnosticStatus.ERROR, "STALE": DiagnosticStatus.STALE}

PARAMETERS = (
    # name, type, default, description
    ("bridge.spans", Parameter.Type.DOUBLE_ARRAY, None, "span lengths, m, left to right"),
    ("bridge.flexural_rigidity", Parameter.Type.DOUBLE_ARRAY, None,
     "EI, N·m²: one value or one per span"),
    ("bridge.mass_per_length", Parameter.Type.DOUBLE_ARRAY, None,
     "mass per length, kg/m: one value or one per span"),
    ("modes", Parameter.Type.INTEGER, 5, "bridge-dominated frequencies to publish"),
    ("vehicle_classes_file", Parameter.Type.STRING, "", "YAML of named vehicle parameter sets"),
    ("default_vehicle_class", Parameter.Type.STRING, "",
     "class for vehicles whose parameters never arrived (empty: none)"),
    ("max_solve_rate_hz", Parameter.Type.DOUBLE, 20.0, "at most this many solves per second"),
    ("position_tolerance_m", Parameter.Type.DOUBLE, 0.05,
     "a vehicle moving less than this is not a new layout, m"),
    ("warn_deviation_percent", Parameter.Type.DOUBLE, 1.0,
     "|measured − predicted| / predicted at which a mode is WARN, %"),
    ("error_deviation_percent", Parameter.Type.DOUBLE, 3.0,
     "|measured − predicted| / predicted at which a mode is ERROR, %"),
    ("measurement_timeout_s", Parameter.Type.DOUBLE, 10.0,
     "no measurement for this long makes the modes STALE, s"),
)


class Settings:
    """Validated node parameters and what is built from them."""

    def __init__(self, values: dict):
        def num(name: str, lo: float = 0.0, strict: bool = True) -> float:
            v = values[name]
            if not isinstance(v, (int, float)) or not math.isfinite(v) or \
                    (v <= lo if strict else v < lo):
                raise BridgeModalError(f"{name}: must be {'>' if strict else '≥'} {lo:g}, "
                                       f"got {v!r}")
            return float(v)

        for key in ("bridge.spans", "bridge.flexural_rigidity", "bridge.mass_per_length"):
            if values.get(key) is None:
                raise BridgeModalError(f"{key}: parameter not set")
        self.bridge = Bridge(spans=tuple(values["bridge.spans"]),
                             flexural_rigidity=tuple(values["bridge.flexural_rigidity"]),
                             mass_per_length=tuple(values["bridge.mass_per_length"]))
        modes = values["modes"]
        if not isinstance(modes, int) or isinstance(modes, bool) or not 1 <= modes <= 100:
            raise BridgeModalError(f"modes: must be an integer in 1…100, got {modes!r}")
        self.modes = modes
        path = values["vehicle_classes_file"]
        self.classes = load_vehicle_classes(path) if path else {}
        self.default_class = values["default_vehicle_class"]
        if self.default_class and self.default_class not in self.classes:
            raise BridgeModalError(f"default_vehicle_class: {self.default_class!r} is not in "
                                   f"vehicle_classes_file {path!r}")
        self.max_rate = num("max_solve_rate_hz")
        self.tolerance = num("position_tolerance_m", strict=False)
        self.warn = num("warn_deviation_percent")
        self.error = num("error_deviation_percent")
        if self.error < self.warn:
            raise BridgeModalError(f"error_deviation_percent: must be ≥ warn_deviation_percent "
                                   f"({self.warn:g}), got {self.error:g}")
        self.timeout = num("measurement_timeout_s")


def _stamp_s(stamp) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


class ModalMonitor(Node):
    """The ``bridge_modal_monitor`` node. Raises BridgeModalError if its parameters are
    invalid at start."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        for name, ptype, default, text in PARAMETERS:
            desc = ParameterDescriptor(description=text, type=ptype.value)
            self.declare_parameter(name, ptype if default is None else default, desc)
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._settings = Settings(self._values())
        self._reset_state(self._settings)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._pending: tuple[float, object] | None = None
        self._last_names: tuple[Sequence[str], Sequence[float], float] | None = None
        self._prediction: Prediction | None = None
        self._measured = None
        self._measured_at = -math.inf
        self._problem = ""
        self._problem_level = DiagnosticStatus.OK
        self._solves = 0

        params_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(JointState, "traffic/vehicle_positions", self._on_positions, 10)
        self.create_subscription(DiagnosticArray, "traffic/vehicle_parameters",
                                 self._on_parameters, params_qos)
        self.create_subscription(Float64MultiArray, "modal/measured_frequencies",
                                 self._on_measured, 10)
        self._pub_pred = self.create_publisher(Float64MultiArray, "modal/predicted_frequencies",
                                               10)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(1.0, self._publish_diagnostics)
        self._running = True
        self._thread = threading.Thread(target=self._solve_loop, name="bridge_modal_solver",
                                        daemon=True)
        self._thread.start()

    # ---- parameters --------------------------------------------------------------------
    def _values(self, override: dict | None = None) -> dict:
        vals = {}
        for name, *_ in PARAMETERS:
            p = self.get_parameter(name)
            vals[name] = None if p.type_ == Parameter.Type.NOT_SET else p.value
        if override:
            vals.update(override)
        for key in ("bridge.spans", "bridge.flexural_rigidity", "bridge.mass_per_length"):
            if vals[key] is not None:
                vals[key] = list(vals[key])
        return vals

    def _reset_state(self, settings: Settings) -> None:
        self._traffic = TrafficState(settings.bridge, settings.classes, settings.default_class,
                                     settings.tolerance)
        self._predictor = Predictor(settings.bridge, settings.modes)

    def _on_set_parameters(self, params) -> SetParametersResult:
        try:
            new = Settings(self._values({p.name: p.value for p in params}))
        except BridgeModalError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        with self._lock:
            old_params = self._traffic.params
            self._settings = new
            self._reset_state(new)
            self._traffic.params.update(old_params)
            if self._last_names is not None:
                self._requeue()
        return SetParametersResult(successful=True)

    # ---- inputs ------------------------------------------------------------------------
    def _report(self, level: int, text: str) -> None:
        with self._lock:
            self._problem, self._problem_level = text, level
        self.get_logger().warning(text, throttle_duration_sec=5.0)
        self._publish_diagnostics()

    def _on_positions(self, msg: JointState) -> None:
        stamp = _stamp_s(msg.header.stamp)
        try:
            with self._lock:
                # Kept even if it fails: parameters that arrive later re-try this layout.
                self._last_names = (list(msg.name), list(msg.position), stamp)
                scenario = self._traffic.scenario(list(msg.name), list(msg.position))
                self._pending = (stamp, scenario)
                self._wake.notify()
        except BridgeModalError as exc:
            self._report(DiagnosticStatus.WARN, f"vehicle positions dropped: {exc}")

    def _requeue(self) -> None:
        names, positions, stamp = self._last_names
        try:
            self._pending = (stamp, self._traffic.scenario(names, positions))
            self._wake.notify()
        except BridgeModalError:
            pass

    def _on_parameters(self, msg: DiagnosticArray) -> None:
        problems = []
        with self._lock:
            for status in msg.status:
                try:
                    self._traffic.update_parameters(status.name,
                                                    {kv.key: kv.value for kv in status.values})
                except BridgeModalError as exc:
                    problems.append(str(exc))
            if self._last_names is not None:
                self._requeue()
        if problems:
            self._report(DiagnosticStatus.WARN, "vehicle parameters dropped: " + "; ".join(
                problems[:3]) + (f" (+{len(problems) - 3} more)" if len(problems) > 3 else ""))

    def _on_measured(self, msg: Float64MultiArray) -> None:
        try:
            f = validate_measured(msg.data)
        except BridgeModalError as exc:
            self._report(DiagnosticStatus.WARN, f"measured frequencies dropped: {exc}")
            return
        with self._lock:
            self._measured = f
            self._measured_at = time.monotonic()
        self._publish_diagnostics()

    # ---- solving -----------------------------------------------------------------------
    def _solve_loop(self) -> None:
        last_start = -math.inf
        while True:
            with self._wake:
                while self._running and self._pending is None:
                    self._wake.wait(timeout=0.5)
                if not self._running:
                    return
                # Cap the rate: wait out the interval, then take the newest layout.
                wait = last_start + 1.0 / self._settings.max_rate - time.monotonic()
                if wait > 0:
                    self._wake.wait(timeout=wait)
                    if not self._running:
                        return
                stamp, scenario = self._pending
                self._pending = None
                traffic, predictor = self._traffic, self._predictor
                if not traffic.changed(scenario):
                    continue
            last_start = time.monotonic()
            try:
                t0 = time.perf_counter()
                predicted, result = predictor.predict(scenario)
                dt = time.perf_counter() - t0
            except BridgeModalError as exc:
                self._report(DiagnosticStatus.ERROR, f"solve failed: {exc}")
                continue
            except Exception as exc:  # noqa: BLE001 - a numerical failure must not stop the node
                # Reported as ERROR on /diagnostics and logged; the last good prediction stays
                # and the next layout is tried.
                self._report(DiagnosticStatus.ERROR,
                             f"solve failed ({type(exc).__name__}): {exc}")
                continue
            with self._lock:
                if traffic is not self._traffic:     # parameters changed meanwhile
                    continue
                traffic.mark_solved(scenario)
                self._prediction = Prediction(stamp, predicted, predictor.bare_hz, result, dt)
                self._solves += 1
                self._problem, self._problem_level = "", DiagnosticStatus.OK
            self._publish(self._pub_pred, Float64MultiArray(data=list(predicted)))
            self._publish_diagnostics()

    # ---- outputs -----------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        with self._lock:
            pred, s = self._prediction, self._settings
            measured, age = self._measured, time.monotonic() - self._measured_at
            problem, problem_level = self._problem, self._problem_level
        arr = DiagnosticArray()
        if pred is not None:
            arr.header.stamp.sec = int(math.floor(pred.stamp_s))
            arr.header.stamp.nanosec = int((pred.stamp_s - math.floor(pred.stamp_s)) * 1e9)
        else:
            arr.header.stamp = self.get_clock().now().to_msg()
        prefix = f"{self.get_namespace().rstrip('/')}/{self.get_name()}"
        solver = DiagnosticStatus(name=f"{prefix}: solver", hardware_id=prefix)
        r = pred.result if pred else None
        solver.level = problem_level if problem else (
            DiagnosticStatus.OK if r is None or r.count_verified else DiagnosticStatus.WARN)
        solver.message = problem or ("waiting for traffic" if r is None else
                                     "solved" if r.count_verified else "not proved complete")
        solver.values = [
            KeyValue(key="vehicles_on_deck", value=str(len(r.vehicles_on_deck)) if r else "0"),
            KeyValue(key="vehicles_left_out", value=",".join(r.vehicles_left_out) if r else ""),
            KeyValue(key="solve_time_ms", value=f"{pred.solve_time_s * 1e3:.3f}" if pred else ""),
            KeyValue(key="count_verified", value=str(r.count_verified).lower() if r else ""),
            KeyValue(key="last_problem", value=problem),
        ]
        arr.status.append(solver)
        if pred is not None:
            for st in compare(pred.predicted_hz, pred.bare_hz, measured, age,
                              warn_percent=s.warn, error_percent=s.error, timeout_s=s.timeout):
                arr.status.append(self._mode_status(prefix, st))
        self._publish(self._pub_diag, arr)

    def _publish(self, publisher, msg) -> None:
        """Publish unless the node is going down (the solver thread may race a shutdown)."""
        if not self._running or not self.context.ok():
            return
        try:
            publisher.publish(msg)
        except Exception:  # noqa: BLE001 - rclpy raises several types once its context is gone
            if self._running and self.context.ok():
                raise

    @staticmethod
    def _mode_status(prefix: str, st: ModeStatus) -> DiagnosticStatus:
        def fmt(v: float) -> str:
            return "" if math.isnan(v) else f"{v:.10g}"
        msg = {"OK": "measured matches prediction", "WARN": "deviation above warning level",
               "ERROR": "deviation above error level", "STALE": "no recent measurement"}
        text = msg[st.level] if not (st.level == "WARN" and math.isnan(st.measured_hz)) \
            else "no measured frequency near the prediction"
        return DiagnosticStatus(
            level=_LEVEL[st.level], name=f"{prefix}: mode {st.index}", hardware_id=prefix,
            message=text, values=[
                KeyValue(key="predicted_hz", value=fmt(st.predicted_hz)),
                KeyValue(key="bare_hz", value=fmt(st.bare_hz)),
                KeyValue(key="measured_hz", value=fmt(st.measured_hz)),
                KeyValue(key="deviation_percent", value=fmt(st.deviation_percent)),
                KeyValue(key="traffic_shift_percent", value=fmt(st.traffic_shift_percent)),
                KeyValue(key="compensated_hz", value=fmt(st.compensated_hz)),
            ])

    def latest_prediction(self) -> Prediction | None:
        """The last published prediction (for tests and embedding)."""
        with self._lock:
            return self._prediction

    def destroy_node(self) -> None:
        with self._wake:
            self._running = False
            self._wake.notify_all()
        self._thread.join(timeout=5.0)
        super().destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``modal_monitor``: exit 0 on SIGINT/SIGTERM, 1 on invalid parameters."""
    args = list(sys.argv if argv is None else argv)
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = ModalMonitor()
        except (BridgeModalError, ParameterException) as exc:
            sys.stderr.write(f"modal_monitor: error: {exc}\n")
            return 1
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
