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
* in  ``modal/measured_frequencies`` std_msgs/Float64MultiArray — Hz, ascending; compared with
  the prediction of its moment, or over the ``measurement_window_s`` before it when > 0.
* in  ``modal/identified_modes`` diagnostic_msgs/DiagnosticArray — the identifier's stamped
  output (``io/identified.py``): compared with the time-weighted mean prediction over its
  window; while it arrives, the plain array is its duplicate and ignored.
* in  ``environment/temperature`` sensor_msgs/Temperature (best effort) — deck temperature,
  °C, one or more sensors (told apart by header.frame_id); the baseline's input.
* service ``~/start_training``, ``~/stop_training`` std_srvs/Trigger — collect healthy windows,
  then fit the baseline and save it to ``baseline_file``.
* service ``~/record_intervention`` std_srvs/Trigger — a known intervention (maintenance, a new
  sensor): the drift index and persistence restart, and a new training segment starts.
* out ``modal/predicted_frequencies`` std_msgs/Float64MultiArray — the loaded frequencies of
  the ``modes`` lowest bridge modes (each bare mode's loaded counterpart), Hz, ascending.
* out ``/diagnostics`` diagnostic_msgs/DiagnosticArray — solver status and one status per mode.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from typing import TYPE_CHECKING, Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock as SteadyClock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import (DurabilityPolicy, QoSPolicyKind, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from sensor_msgs.msg import JointState, Temperature
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from bridge_modal.errors import BridgeModalError
from bridge_modal.interface import (DIAGNOSTICS, IDENTIFIED, MEASURED, MONITOR_NODE,
                                    MONITOR_PARAMETERS, POSITIONS, PREDICTED, TEMPERATURE,
                                    VEHICLE_PARAMETERS)
from bridge_modal.workflows.baseline_file import BaselineStore
from bridge_modal.io.history import HistoryWriter
from bridge_modal.io.paths import params_file_dirs
from bridge_modal.monitoring.health import open_health
from bridge_modal.monitoring import (DEFAULTS, Level, MonitorSettings, Prediction,
                                     SolveSchedule)
from bridge_modal.monitoring.diagnostics import stamp_ns
from bridge_modal.monitoring.monitor import Monitor, Step
from bridge_modal.monitoring.settings import RANGES
from bridge_modal.ros.messages import PARAMETER_TYPES, status_message
from bridge_modal.ros.recorder import Recorder

NODE_NAME = MONITOR_NODE
#: Parameters that can only be given at start (files the node opens once).
READ_ONLY = tuple(p.name for p in MONITOR_PARAMETERS if p.read_only)
#: History kept for vehicle announcements (one message per vehicle is common): a late joiner
#: gets up to this many from a transient-local publisher that holds them.
PARAMETERS_DEPTH = 5000
#: (name, type, description) of each parameter, from the interface table (defaults:
#: ``monitoring.DEFAULTS``).
PARAMETERS = tuple((p.name, PARAMETER_TYPES[p.kind],
                    p.text + ("; set at start" if p.read_only else ""))
                   for p in MONITOR_PARAMETERS)


def _stamp_ns(stamp) -> int:
    return stamp_ns(stamp.sec, stamp.nanosec)


def descriptor(name: str, ptype: Parameter.Type, text: str) -> ParameterDescriptor:
    """The descriptor of parameter ``name``: its text, type, whether it is read-only, and the
    range the settings allow (``monitoring.settings.RANGES``; a low bound that is itself
    excluded is named in ``additional_constraints``, since ROS ranges are closed)."""
    desc = ParameterDescriptor(description=text, type=ptype.value, read_only=name in READ_ONLY)
    if name in RANGES:
        lo, hi, strict = RANGES[name]
        if ptype == Parameter.Type.INTEGER:
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
        if strict:
            desc.additional_constraints = f"> {lo:g}"
    return desc


if TYPE_CHECKING:
    # The mixin is only ever part of an rclpy node (ModalMonitor, ManagedModalMonitor): typed
    # as one, so that its calls to the node's API are checked.
    _NodeBase = Node
else:
    _NodeBase = object


class MonitorWork(_NodeBase):
    """The monitor's work, in the phases a managed node goes through; mixed into an rclpy
    node (:class:`ModalMonitor` runs them all at once, ``ros.managed.ManagedModalMonitor``
    one lifecycle transition each).

    * :meth:`_declare` — parameters with their descriptors, and the update callback;
    * :meth:`_configure` — validate the parameters, open the baseline, build the state
      (BridgeModalError, nothing changed, if they are invalid);
    * :meth:`_activate` — subscriptions, services, publishers, timers, the recorder and the
      solver thread (BridgeModalError, nothing left running, if the recording cannot start);
    * :meth:`_deactivate` — all of that stopped and released, the recording closed with its
      footer; the state (traffic, history, health) stays for the next activation;
    * :meth:`_release` — the state dropped.
    """

    _settings: MonitorSettings | None = None
    _running = False
    _recorder: Recorder | None = None
    # Made by _configure, dropped by _release (only configured phases use them).
    _monitor: Monitor
    _schedule: SolveSchedule

    def _declare(self) -> None:
        for name, ptype, text in PARAMETERS:
            default = DEFAULTS.get(name)
            self.declare_parameter(name, ptype if default is None else default,
                                   descriptor(name, ptype, text))
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._entities: list = []          # what _activate created, for _deactivate
        self._recordings: list[str] = []
        # Relative file parameters are also looked for beside the params files the node was
        # started with (their paths are on the command line, which rclpy does not keep).
        self._config_dirs = params_file_dirs(sys.argv)
        self.add_on_set_parameters_callback(self._on_set_parameters)

    def _configure(self) -> None:
        settings = MonitorSettings(self._values(), self._config_dirs)
        # The measurement side: pairing, windows, the last problem (one state machine with the
        # offline replay; times from the node's clock here).
        health = None
        if settings.health.baseline_file:
            health, level, text = open_health(settings.health,
                                              BaselineStore(settings.health.baseline_file))
            # (rclpy ties a log call site to one severity: one call per level.)
            if level == "ERROR":
                self.get_logger().error(text)
            elif level == "WARN":
                self.get_logger().warning(text)
            elif text:
                self.get_logger().info(text)
        history: HistoryWriter | None = None
        history_problem, kept = "", None
        if settings.history_file:
            from bridge_modal.io.history import WindowHistory, read_history
            try:
                history = HistoryWriter(WindowHistory(settings.history_file, settings.bridge))
            except (BridgeModalError, OSError) as exc:
                history_problem = f"{exc}; monitoring goes on without a history"
                self.get_logger().error(history_problem)
            else:
                try:
                    kept = read_history(settings.history_file)
                except (BridgeModalError, OSError) as exc:
                    history_problem = f"{exc}; the span locator starts afresh"
                    self.get_logger().error(history_problem)
        monitor = Monitor(settings, health)
        monitor.meas.history = history
        if kept is not None:
            # A restart continues the per-span evidence the history kept.
            n = monitor.meas.resume(kept)
            if n:
                self.get_logger().info(f"spans: continued from {n} window(s) of "
                                       f"{settings.history_file}")
        if history_problem:
            monitor.report("ERROR", history_problem, "history")
        with self._lock:
            self._settings = settings
            self._monitor = monitor
            self._schedule = SolveSchedule(settings.max_solve_rate_hz)
            self._duplicate = ""

    def _activate(self) -> None:
        # The recording first, so that a bad record_path fails before anything is running.
        # A managed node activated again records beside its earlier file (never over it).
        assert self._settings is not None, "activated before configured"
        path = self._settings.record_path
        if path:
            if self._recordings:
                stem, dot, ext = path.rpartition(".")
                path = (f"{stem}.{len(self._recordings) + 1}.{ext}" if dot and "/" not in ext
                        else f"{path}.{len(self._recordings) + 1}")
            self._recorder = Recorder(self, path, hardware_id=self._hardware_id())
            self._recordings.append(str(self._recorder.path))
        # Parameters are latched (transient local): a late joiner gets every announcement the
        # publisher still holds, up to this depth. A transient-local reader does not match a
        # volatile writer (what `ros2 topic pub` gives), so a second, volatile subscription
        # hears those; an announcement heard twice is applied twice, to the same effect.
        params_qos = QoSProfile(depth=PARAMETERS_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
        volatile_qos = QoSProfile(depth=PARAMETERS_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.VOLATILE)
        sub, srv, pub = self.create_subscription, self.create_service, self.create_publisher
        ents = [
            # Best effort hears both best-effort (sensor-data) and reliable publishers: a
            # traffic system that publishes positions as sensor data is heard too. Each layout
            # supersedes the last, so a layout lost in transit costs nothing lasting.
            sub(JointState, POSITIONS, self._on_positions,
                qos_profile_sensor_data),
            # The best-effort subscription below hears any announcer, so these two do not
            # complain (in rclpy's log) of a publisher they cannot match.
            sub(DiagnosticArray, VEHICLE_PARAMETERS, self._on_parameters,
                params_qos, event_callbacks=SubscriptionEventCallbacks(
                    incompatible_qos=lambda event: None)),
            sub(DiagnosticArray, VEHICLE_PARAMETERS, self._on_parameters,
                volatile_qos, event_callbacks=SubscriptionEventCallbacks(
                    incompatible_qos=lambda event: None)),
            # A best-effort announcer matches neither of the two above.
            sub(DiagnosticArray, VEHICLE_PARAMETERS, self._on_parameters,
                qos_profile_sensor_data),
            sub(Float64MultiArray, MEASURED, self._on_measured,
                qos_profile_sensor_data),
            sub(DiagnosticArray, IDENTIFIED, self._on_identified,
                qos_profile_sensor_data),
            # The identifier latches its last windows: a monitor that starts late gets them
            # here (a window heard on both subscriptions is judged once).
            sub(DiagnosticArray, IDENTIFIED, self._on_identified,
                QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL),
                event_callbacks=SubscriptionEventCallbacks(
                    incompatible_qos=lambda event: None)),
            sub(Temperature, TEMPERATURE, self._on_temperature,
                qos_profile_sensor_data),
            srv(Trigger, "~/start_training", self._on_start_training),
            srv(Trigger, "~/stop_training", self._on_stop_training),
            srv(Trigger, "~/record_intervention", self._on_intervention)]
        self._pub_pred = pub(Float64MultiArray, PREDICTED, 10,
                             event_callbacks=self._incompatible(PREDICTED))
        self._pub_diag = pub(DiagnosticArray, DIAGNOSTICS, 10,
                             event_callbacks=self._incompatible(DIAGNOSTICS))
        # The heartbeat and the graph check run on wall time: aggregators mark a status stale
        # after 5 s without an update, whatever the time source.
        steady = SteadyClock(clock_type=ClockType.STEADY_TIME)
        self._name_timer = self.create_timer(2.0, self._check_name_is_unique, clock=steady)
        ents += [self._pub_pred, self._pub_diag, self.create_timer(
            1.0, self._publish_diagnostics, clock=steady), self._name_timer]
        self._entities = ents
        self._running = True
        self._thread = threading.Thread(target=self._solve_loop, name="bridge_modal_solver",
                                        daemon=True)
        self._thread.start()
        r = self.resolve_topic_name
        self.get_logger().info(
            f"listening to {r(POSITIONS)}, "
            f"{r(VEHICLE_PARAMETERS)}, {r(MEASURED)}, "
            f"{r(IDENTIFIED)}, {r(TEMPERATURE)}; publishing "
            f"{r(PREDICTED)} and /diagnostics"
            + (f"; recording to {self._recorder.path}" if self._recorder else ""))

    def _incompatible(self, topic: str) -> PublisherEventCallbacks:
        """Say on the status (not only in rclpy's log) that a subscriber asks for a QoS this
        publisher does not offer, and so hears nothing."""
        def on_event(event) -> None:
            try:
                policy = QoSPolicyKind(event.last_policy_kind).name.lower()
            except ValueError:
                policy = str(event.last_policy_kind)
            self._report("WARN", f"{topic}: {event.total_count} subscriber(s) request a QoS "
                         f"this node does not offer ({policy}: it publishes reliable, "
                         "volatile); they receive nothing", "qos")
        return PublisherEventCallbacks(incompatible_qos=on_event)

    def _deactivate(self) -> None:
        with self._wake:
            was_running, self._running = self._running, False
            self._wake.notify_all()
        if was_running:
            self._thread.join(timeout=5.0)
        for entity in self._entities:
            kind = type(entity).__name__
            getattr(self, {"Subscription": "destroy_subscription", "Service": "destroy_service",
                           "Publisher": "destroy_publisher", "Timer": "destroy_timer"}[kind])(
                entity)
        self._entities = []
        if self._recorder is not None:
            self._recorder.close()
            self._recorder = None

    def _close_history(self) -> None:
        monitor = getattr(self, "_monitor", None)
        if monitor is not None and monitor.meas.history is not None:
            monitor.meas.history.history.close()
            monitor.meas.history = None

    def _release(self) -> None:
        self._close_history()
        with self._lock:
            self._settings = None
            for name in ("_monitor", "_schedule"):
                self.__dict__.pop(name, None)

    # ---- parameters --------------------------------------------------------------------
    def _values(self, override: dict | None = None) -> dict:
        vals: dict[str, Any] = {}
        for name, *_ in PARAMETERS:
            p = self.get_parameter(name)
            vals[name] = None if p.type_ == Parameter.Type.NOT_SET else p.value
        if override:
            vals.update(override)
        for key in ("bridge.spans", "bridge.flexural_rigidity", "bridge.mass_per_length",
                    "alarm_persistence"):
            if vals[key] is not None:
                vals[key] = list(vals[key])
        return vals

    def _on_set_parameters(self, params) -> SetParametersResult:
        if self._settings is None:
            # Not configured (a managed node): configure validates them all together.
            return SetParametersResult(successful=True)
        try:
            new = MonitorSettings(self._values({p.name: p.value for p in params}),
                                  self._config_dirs)
            if new.record_path != self._settings.record_path:
                raise BridgeModalError(f"record_path: can only be set at start (is "
                                       f"{self._settings.record_path!r}, got "
                                       f"{new.record_path!r})")
            if new.health.baseline_file != self._settings.health.baseline_file:
                raise BridgeModalError(f"baseline_file: can only be set at start (is "
                                       f"{self._settings.health.baseline_file!r}, got "
                                       f"{new.health.baseline_file!r})")
        except BridgeModalError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        with self._lock:
            self._settings = new
            self._schedule = SolveSchedule(new.max_solve_rate_hz)
            self._monitor.with_settings(new)
            if self._monitor.pending is not None:
                self._schedule.arrived(time.monotonic(), periodic=False)
                self._wake.notify()
        return SetParametersResult(successful=True)

    def _check_name_is_unique(self) -> None:
        """Warn once if another node on the graph has this node's name and namespace: their
        parameters, services and statuses would collide."""
        self._name_timer.cancel()
        mine = (self.get_name(), self.get_namespace())
        twins = sum(1 for n in self.get_node_names_and_namespaces() if tuple(n) == mine)
        if twins > 1:
            self._duplicate = (f"{twins} nodes named {self.get_fully_qualified_name()} on the "
                               "graph: parameters, services and /diagnostics collide (remap "
                               "__node or __ns)")
            self.get_logger().warning(self._duplicate)

    # ---- inputs ------------------------------------------------------------------------
    def _now_ns(self) -> int:
        """The node's clock (ns): simulated time under use_sim_time, so that a bag replayed at
        any rate ages measurements as it was recorded. (The solve-rate cap alone is on the
        monotonic clock: it protects the CPU, whatever the time source.)"""
        return self.get_clock().now().nanoseconds

    def _report(self, level: str, text: str, source: str = "") -> None:
        with self._lock:
            step = self._monitor.report(level, text, source)
        self._apply(step)

    def _apply(self, step: Step) -> None:
        """Carry out what the monitor asked (called without the lock)."""
        if step.problem:
            self.get_logger().warning(step.problem, throttle_duration_sec=5.0)
        for line in step.logs:
            self.get_logger().warning(line)
        if step.predicted_hz is not None:
            self._publish(self._pub_pred, Float64MultiArray(data=list(step.predicted_hz)))
        if step.diagnostics:
            self._publish_diagnostics()

    def _on_positions(self, msg: JointState) -> None:
        with self._lock:
            # Integer ns, kept exact for the prediction's stamp.
            step = self._monitor.positions(list(msg.name), list(msg.position),
                                           _stamp_ns(msg.header.stamp))
            if step.wake:
                self._schedule.arrived(time.monotonic())
                self._wake.notify()
        self._apply(step)

    def _on_parameters(self, msg: DiagnosticArray) -> None:
        with self._lock:
            step = self._monitor.parameters(
                [(st.name, {kv.key: kv.value for kv in st.values}) for st in msg.status])
            if step.wake:
                self._schedule.arrived(time.monotonic(), periodic=False)
                self._wake.notify()
        self._apply(step)

    def _on_measured(self, msg: Float64MultiArray) -> None:
        with self._lock:
            step = self._monitor.measured(msg.data, self._now_ns())
            if step.wake:
                self._wake.notify()          # the pending layout may now be urgent
        self._apply(step)

    def _on_identified(self, msg: DiagnosticArray) -> None:
        with self._lock:
            step = self._monitor.identified(msg.status, self._now_ns())
        self._apply(step)

    def _on_temperature(self, msg: Temperature) -> None:
        with self._lock:
            step = self._monitor.temperature(_stamp_ns(msg.header.stamp), msg.temperature,
                                             msg.header.frame_id)
        self._apply(step)

    def _on_start_training(self, request, response):
        return self._training_service("start_training", lambda h: h.start_training(),
                                      response)

    def _on_stop_training(self, request, response):
        def stop(health) -> str:
            b = health.stop_training()
            knot = f", freezing knot {b.knot_c:g} °C" if math.isfinite(b.knot_c) else ""
            return (f"baseline fitted ({b.model} model{knot}, {min(b.windows)} windows) and "
                    f"saved to {health.settings.baseline_file}")
        return self._training_service("stop_training", stop, response)

    def _hardware_id(self) -> str:
        """The statuses' hardware_id: the bridge_id parameter, else the node's full name
        (unique on the graph, so two monitors' statuses on the global /diagnostics stay
        apart)."""
        bridge_id = self._settings.bridge_id if self._settings is not None else ""
        return bridge_id or self.get_fully_qualified_name()

    def _on_intervention(self, request, response):
        # The node's clock (sim time under a replay) stamps the intervention.
        now_s = self.get_clock().now().nanoseconds * 1e-9
        return self._training_service("record_intervention",
                                      lambda h: h.intervention(now_s), response)

    def _training_service(self, name: str, action, response):
        """Run ``action(health)`` for a std_srvs/Trigger call: its text is the answer; a
        BridgeModalError is a failed answer with the reason (a fitted baseline that could not
        be saved is in use all the same, but the answer is a failure: it is not on disk)."""
        with self._lock:
            health = self._monitor.meas.health
            try:
                if health is None:
                    raise BridgeModalError("baseline_file: not set, so there is nothing to train")
                response.message, response.success = action(health), True
            except BridgeModalError as exc:
                response.success, response.message = False, str(exc)
        if response.success:
            self.get_logger().info(f"{name}: {response.message}")
        else:
            self.get_logger().error(f"{name}: {response.message}")
        self._publish_diagnostics()
        return response

    def _measurement_waits_for_pending(self) -> bool:
        """A measurement waits for the pending layout, its own moment (called with the lock
        held). Once that layout is superseded, the measurement takes the next solve, like any
        coalesced layout."""
        pending = self._monitor.pending
        return pending is not None and self._monitor.meas.waits_for(pending[0] * 1e-9)

    # ---- solving -----------------------------------------------------------------------
    def _solve_loop(self) -> None:
        while True:
            with self._wake:
                while self._running and self._monitor.pending is None:
                    self._wake.wait(timeout=0.5)
                if not self._running:
                    return
                # Cap the rate, in phase with the input (monitoring.SolveSchedule): new
                # layouts arriving meanwhile wake the wait and replace the pending one.
                while self._running and (left := self._schedule.wait_s(
                        time.monotonic(), urgent=self._measurement_waits_for_pending())) > 0:
                    self._wake.wait(timeout=left)
                if not self._running:
                    return
                monitor = self._monitor
                job = monitor.take_pending()
                if job is None:
                    continue            # the current prediction still holds for this layout
                self._schedule.started(time.monotonic())
            # The solve runs off the lock: inputs keep arriving meanwhile.
            t0 = time.perf_counter()
            solved = monitor.predict(job)
            dt = time.perf_counter() - t0
            with self._lock:
                step = monitor.commit(solved, dt)
            self._apply(step)

    # ---- outputs -----------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        # The node's own problems first: a recording that stopped is an ERROR for as long as
        # the node runs; a name taken twice a WARN.
        problems = [(Level.WARN, self._duplicate)] if self._duplicate else []
        if self._recorder is not None and self._recorder.failed:
            problems.append((Level.ERROR, self._recorder.failed))
        # Stamped now (node clock): a status that keeps the last layout's stamp looks frozen
        # while traffic stands still. The layout's own stamp is a value of the solver status.
        now = self.get_clock().now()
        with self._lock:
            statuses = self._monitor.diagnostics(self.get_name(), self._hardware_id(),
                                                 now.nanoseconds, problems)
        arr = DiagnosticArray()
        arr.header.stamp = now.to_msg()
        arr.status = [status_message(st) for st in statuses]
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

    def latest_prediction(self) -> Prediction | None:
        """The last published prediction (for tests and embedding)."""
        with self._lock:
            return self._monitor.prediction


class ModalMonitor(MonitorWork, Node):
    """The ``bridge_modal_monitor`` node, working from the start. Raises BridgeModalError if
    its parameters are invalid or its recording cannot start."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._declare()
        self._configure()
        self._activate()

    def destroy_node(self) -> None:
        self._deactivate()
        self._close_history()
        super().destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``modal_monitor``: exit 0 on SIGINT/SIGTERM/SIGHUP, 1 on invalid
    parameters."""
    from bridge_modal.ros.runner import run_node, usage
    return run_node("modal_monitor", ModalMonitor, argv,
                    usage("modal_monitor", __doc__, PARAMETERS))


if __name__ == "__main__":
    raise SystemExit(main())
