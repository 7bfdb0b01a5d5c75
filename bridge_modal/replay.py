"""Offline replay: a recorded traffic bag through the monitor's logic, with no DDS.

The bag's messages are taken in log-time order; vehicle parameters and layouts rebuild the
traffic state exactly as the node does (:class:`~bridge_modal.monitoring.TrafficState`), every
layout that really changed is solved (warm-started, :class:`~bridge_modal.monitoring.Predictor`)
and measured frequencies are compared with the prediction of the moment. Time comes only from
the messages, so replaying a bag twice gives identical results. Unlike the live node there is no
solve-rate cap: every changed layout is solved.

Outputs: rows (:class:`~bridge_modal.report.Row`) for CSV and plot, and optionally an MCAP of
what the node would have published (``/modal/predicted_frequencies``, ``/diagnostics``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from typing import Callable, Iterable


from bridge_modal.errors import BridgeModalError
from bridge_modal.io.bag import TOPICS, BagMessage, BagWriter, read_bag
from bridge_modal.io.baseline_file import ReadOnlyStore
from bridge_modal.monitoring import (MeasurementState, MonitorSettings, Prediction, Predictor,
                                     SolveSchedule, TrafficState, compare,
                                     diagnostics_report, validate_measured)
from bridge_modal.monitoring.health import HealthMonitor, open_health
from bridge_modal.monitoring.identifier import DeckOccupancy
from bridge_modal.monitoring.diagnostics import stamp_ns
from bridge_modal.monitoring.settings import MAX_WINDOW_S
from bridge_modal.core.layout import build_layout
from bridge_modal.report import Row

#: The replayed monitor's node name and full name (its statuses' name prefix and default
#: hardware_id, as the node writes them).
PREFIX = "bridge_modal_monitor"
FULL_NAME = "/bridge_modal_monitor"


def topic_kind(topic: str, type_name: str) -> str:
    """Which monitor input a bag topic is ("positions", "parameters", "measured",
    "identified", "temperature") or ""."""
    for suffix, kind, t in (("traffic/vehicle_positions", "positions", "JointState"),
                            ("traffic/vehicle_parameters", "parameters", "DiagnosticArray"),
                            ("modal/measured_frequencies", "measured", "Float64MultiArray"),
                            ("modal/identified_modes", "identified", "DiagnosticArray"),
                            ("environment/temperature", "temperature", "Temperature")):
        if topic.endswith(suffix) and type_name.endswith("/" + t):
            return kind
    return ""


@dataclass
class ReplayResult:
    """What a replay produced.

    Attributes:
        rows: one per solve and per measurement.
        predictions: (layout stamp s, predicted Hz) per solve, in order.
        problems: the input problems met (each also reported in the diagnostics).
        messages: bag messages read.
        assessments: the health judgement of each measurement window (with a
            ``baseline_file``), in order.
        damaged: the corrupted parts of the bag that were skipped (one line each); the rest
            was replayed.
        imu_messages, measurements: accelerometer messages seen, and measured or identified
            frequency messages (a recording with the first and none of the second needs
            ``bridge-modal monitor``).
    """

    rows: list[Row] = field(default_factory=list)
    predictions: list[tuple[float, tuple[float, ...]]] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    messages: int = 0
    assessments: list = field(default_factory=list)
    damaged: list[str] = field(default_factory=list)
    imu_messages: int = 0
    measurements: int = 0


class OfflineMonitor:
    """The node's logic driven serially by bag messages; time is each message's log time."""

    def __init__(self, settings: MonitorSettings, writer: BagWriter | None = None,
                 health: HealthMonitor | None = None, max_solve_rate_hz: float = 0.0):
        """``health``: the alarm side to drive (e.g. one collecting training windows); by
        default the one ``settings.health`` describes, its baseline read, never written.
        ``max_solve_rate_hz``: the node's solve-rate cap (``monitoring.SolveSchedule``, in phase
        with the input) on the bag's log time: a layout that comes too soon waits, and is
        solved when its turn comes unless a newer one replaced it (0: every changed layout,
        at once). Call :meth:`finish` after the last message."""
        self.settings = settings
        self._schedule = SolveSchedule(max_solve_rate_hz) if max_solve_rate_hz > 0 else None
        self._due_ns: int | None = None         # when the waiting layout is taken
        self.traffic = TrafficState(settings.bridge, settings.classes, settings.default_class,
                                    settings.tolerance)
        self.predictor = Predictor(settings.bridge, settings.modes)
        self.prediction: Prediction | None = None
        # The node's measurement state machine, on the bag's log time (s). A baseline is
        # read, never written: training offline is `bridge-modal baseline fit`.
        self.result = ReplayResult()
        if health is None and settings.health.baseline_file:
            health, level, text = open_health(replace(settings.health, training_windows=0),
                                              ReadOnlyStore(settings.health.baseline_file))
            if level != "OK":
                self.result.problems.append(text)
        self.meas = MeasurementState(settings, health)
        # When a vehicle was on the deck: for traffic-aware identification (offline_monitor).
        self.occupancy = DeckOccupancy(keep_s=MAX_WINDOW_S)
        self.last_layout: tuple[list, list, float] | None = None
        self.t0_ns: int | None = None
        self._writer = writer

    def _problem_found(self, level: str, text: str, source: str) -> None:
        self.meas.report(level, text, source)
        self.result.problems.append(text)

    def _take_due(self, now_ns: int) -> None:
        # The waiting layout's turn came before ``now_ns``: solve it then, as the node would.
        while self._due_ns is not None and self._due_ns <= now_ns:
            due = self._due_ns
            wait = self._schedule.wait_s(due * 1e-9)
            if wait > 0:
                self._due_ns = due + max(1, int(wait * 1e9))
                continue
            self._due_ns = None
            self._schedule.started(due * 1e-9)
            self._solve(*self.last_layout, due)

    def finish(self) -> None:
        """The bag ended: a layout still waiting for its turn is solved at it."""
        if self._due_ns is not None:
            self._take_due(self._due_ns + 10**12)

    def feed(self, m: BagMessage) -> None:
        """Handle one bag message."""
        if self._schedule is not None:
            self._take_due(m.log_time_ns)
        self.result.messages += 1
        self.t0_ns = m.log_time_ns if self.t0_ns is None else self.t0_ns
        kind = topic_kind(m.topic, m.type_name)
        msg = m.message
        if kind in ("measured", "identified"):
            self.result.measurements += 1
        elif m.type_name == "sensor_msgs/msg/Imu":
            self.result.imu_messages += 1
        if kind == "parameters":
            problems = []
            for st in msg.status:
                try:
                    self.traffic.update_parameters(st.name, {kv.key: kv.value
                                                             for kv in st.values},
                                                   self.last_layout[2] * 1e-9
                                                   if self.last_layout else None)
                except BridgeModalError as exc:
                    problems.append(str(exc))
            if problems:
                self._problem_found("WARN", "vehicle parameters dropped: " + "; ".join(problems),
                                    "parameters")
            else:
                self.meas.good("parameters")
            if self.last_layout is not None:
                self._solve(*self.last_layout, m.log_time_ns, retry=True)
        elif kind == "positions":
            stamp = stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
            self.last_layout = (list(msg.name), list(msg.position), stamp)
            self.occupancy.add(stamp, self._occupied(list(msg.name), list(msg.position)))
            if self._schedule is None:
                self._solve(*self.last_layout, m.log_time_ns)
                return
            now = m.log_time_ns * 1e-9
            self._schedule.arrived(now)
            wait = self._schedule.wait_s(now)
            if wait > 0:
                self._due_ns = m.log_time_ns + max(1, int(wait * 1e9))
            else:
                self._due_ns = None
                self._schedule.started(now)
                self._solve(*self.last_layout, m.log_time_ns)
        elif kind == "identified":
            try:
                covered = self.meas.identified(msg.status, m.log_time_ns * 1e-9,
                                               self.predictor.bare_shapes_at)
            except BridgeModalError as exc:
                self._problem_found("WARN", f"identified modes dropped: {exc}", "identified")
                return
            if covered is None:
                return                  # a window judged already
            if covered:
                self.meas.good("identified")
                self._emit("measurement", m.log_time_ns)
            else:
                self._problem_found("WARN", "identified modes: no prediction covers their "
                                            "window", "identified")
        elif kind == "temperature":
            try:
                self.meas.temperature(stamp_ns(msg.header.stamp.sec,
                                               msg.header.stamp.nanosec) * 1e-9,
                                      float(msg.temperature), msg.header.frame_id)
                self.meas.good("temperature")
            except BridgeModalError as exc:
                self._problem_found("WARN", f"temperature dropped: {exc}", "temperature")
        elif kind == "measured":
            try:
                f = validate_measured(list(msg.data))
            except BridgeModalError as exc:
                self._problem_found("WARN", f"measured frequencies dropped: {exc}", "measured")
                return
            self.meas.good("measured")
            # Every layout is solved as it comes, so nothing is pending: the current
            # prediction is the one of this moment (before the first, the measurement waits).
            layout_s = self.last_layout[2] * 1e-9 if self.last_layout else None
            if self.meas.plain(f, m.log_time_ns * 1e-9, layout_s, self.prediction,
                               solve_pending=False):
                self._emit("measurement", m.log_time_ns)

    def _occupied(self, names: list, positions: list) -> bool:
        """Whether a layout puts any vehicle on the deck (a vehicle the monitor cannot model
        yet counts as on it: the deck is empty only when that is known)."""
        if not names:
            return False
        try:
            return bool(build_layout(self.traffic.scenario(names, positions)).vehicles)
        except BridgeModalError:
            return True

    def _solve(self, names: list, positions: list, layout_ns: int, t_ns: int,
               retry: bool = False) -> None:
        stamp_s = layout_ns * 1e-9
        try:
            scenario = self.traffic.scenario(names, positions, stamp_s)
        except BridgeModalError as exc:
            if not retry:
                self._problem_found("WARN", f"vehicle positions dropped: {exc}", "positions")
            return
        self.meas.good("positions")
        if self.traffic.stamp_note and not retry:
            self._problem_found("WARN", f"vehicle positions: {self.traffic.stamp_note}",
                                "positions")
        if not self.traffic.changed(scenario):
            return
        try:
            predicted, result = self.predictor.predict(scenario)
        except BridgeModalError as exc:
            self._problem_found("ERROR", f"solve failed: {exc}", "solve")
            return
        self.traffic.mark_solved(scenario)
        # Solve time is wall clock: kept out so that replays repeat exactly.
        self.prediction = Prediction(layout_ns, predicted, self.predictor.bare_hz, result, 0.0)
        self.result.predictions.append((stamp_s, predicted))
        self.meas.solved(self.prediction)
        if self._writer is not None:
            self._writer.write("/modal/predicted_frequencies",
                               {"layout": {"dim": [], "data_offset": 0},
                                "data": list(predicted)}, t_ns)
        self._emit("solve", t_ns)

    def _emit(self, event: str, t_ns: int) -> None:
        if self.prediction is None:
            return
        s, p, ms = self.settings, self.prediction, self.meas
        age = ms.age_s(t_ns * 1e-9)
        statuses = compare(p.predicted_hz, p.bare_hz, ms.measured_hz, age,
                           warn_percent=s.warn, error_percent=s.error, timeout_s=s.timeout,
                           compared_hz=ms.compared_hz, matched=ms.matched)
        if event == "measurement" and ms.assessment is not None and (
                not self.result.assessments or self.result.assessments[-1] is not ms.assessment):
            self.result.assessments.append(ms.assessment)
        self.result.rows.append(Row((t_ns - self.t0_ns) * 1e-9, event,
                                    len(p.result.vehicles_on_deck), tuple(statuses)))
        if self._writer is not None:
            # Stamped with the moment (the bag's log time), as the node stamps with its clock;
            # the layout's stamp is the solver status's layout_stamp_s.
            self._writer.write("/diagnostics", {
                "header": {"stamp": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9},
                           "frame_id": ""},
                "status": diagnostics_report(PREFIX, p, s, ms.measured_hz, age,
                                             hardware_id=s.bridge_id or FULL_NAME,
                                             compared_hz=ms.compared_hz, problem=ms.problem,
                                             problem_level=ms.problem_level,
                                             solve_time=False, window=ms.window,
                                             matched=ms.matched, health=ms.health,
                                             assessment=ms.assessment,
                                             defaulted=tuple(self.traffic.defaulted),
                                             spans=ms.spans)}, t_ns)


def count_messages(path: str | os.PathLike) -> int | None:
    """Messages in a bag according to its summary (None if it has none)."""
    from mcap.reader import make_reader
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - only a progress-bar total; reading reports real errors
        return None
    return summary.statistics.message_count if summary and summary.statistics else None


def replay(path: str | os.PathLike, settings: MonitorSettings, *,
           outputs: str | os.PathLike | None = None,
           progress: Callable[[Iterable], Iterable] | None = None) -> ReplayResult:
    """Replay the bag at ``path`` through the monitor logic with ``settings``; if ``outputs``
    is given, write the node's outputs there as MCAP. ``progress`` wraps the message stream
    (e.g. a tqdm bar)."""
    writer = None
    if outputs is not None:
        writer = BagWriter(outputs, metadata={"bridge_modal": {
            "replay_of": os.path.basename(str(path)), "synthetic": "false"}})
        for topic in ("modal/predicted_frequencies", "/diagnostics"):
            type_name, qos = TOPICS[topic]
            writer.add_topic(topic if topic.startswith("/") else "/" + topic, type_name, qos)
    monitor = OfflineMonitor(settings, writer)
    try:
        # Accelerometer streams are only counted here: left raw (decoding is most of the time).
        stream: Iterable[BagMessage] = read_bag(
            path, damaged=monitor.result.damaged,
            decode=lambda topic, type_name: type_name != "sensor_msgs/msg/Imu")
        for m in (progress(stream) if progress else stream):
            monitor.feed(m)
        monitor.finish()
    finally:
        if writer is not None:
            writer.close()
    if monitor.result.messages == 0 and monitor.result.damaged:
        raise BridgeModalError(f"bag: {str(path)!r} has no readable chunk "
                               f"({monitor.result.damaged[0]})")
    if monitor.result.messages == 0:
        raise BridgeModalError(f"replay: {str(path)!r} holds no messages")
    return monitor.result
