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
from bridge_modal.workflows.baseline_file import ReadOnlyStore
from bridge_modal.monitoring import MonitorSettings, Prediction, SolveSchedule
from bridge_modal.monitoring.monitor import Monitor, Step
from bridge_modal.monitoring.health import HealthMonitor, open_health
from bridge_modal.monitoring.identifier import DeckOccupancy
from bridge_modal.monitoring.diagnostics import stamp_ns
from bridge_modal.interface import (DIAGNOSTICS, IDENTIFIED, MAX_WINDOW_S, MEASURED, POSITIONS,
                                    PREDICTED, TEMPERATURE, VEHICLE_PARAMETERS)
from bridge_modal.core.layout import build_layout
from bridge_modal.report import Row

#: The replayed monitor's node name and full name (its statuses' name prefix and default
#: hardware_id, as the node writes them).
PREFIX = "bridge_modal_monitor"
FULL_NAME = "/bridge_modal_monitor"


def topic_kind(topic: str, type_name: str) -> str:
    """Which monitor input a bag topic is ("positions", "parameters", "measured",
    "identified", "temperature") or ""."""
    for suffix, kind, t in ((POSITIONS, "positions", "JointState"),
                            (VEHICLE_PARAMETERS, "parameters", "DiagnosticArray"),
                            (MEASURED, "measured", "Float64MultiArray"),
                            (IDENTIFIED, "identified", "DiagnosticArray"),
                            (TEMPERATURE, "temperature", "Temperature")):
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
    """The monitor (:class:`~bridge_modal.monitoring.monitor.Monitor`) driven serially by bag
    messages; time is each message's log time."""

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
        self.result = ReplayResult()
        # A baseline is read, never written: training offline is `bridge-modal baseline fit`.
        if health is None and settings.health.baseline_file:
            health, level, text = open_health(replace(settings.health, training_windows=0),
                                              ReadOnlyStore(settings.health.baseline_file))
            if level != "OK":
                self.result.problems.append(text)
        self.monitor = Monitor(settings, health)
        # When a vehicle was on the deck: for traffic-aware identification (offline_monitor).
        self.occupancy = DeckOccupancy(keep_s=MAX_WINDOW_S)
        self.t0_ns: int | None = None
        self._writer = writer

    @property
    def meas(self):
        """The monitor's measurement state (``monitoring.MeasurementState``)."""
        return self.monitor.meas

    @property
    def predictor(self):
        """The monitor's predictor (``monitoring.Predictor``)."""
        return self.monitor.predictor

    @property
    def prediction(self) -> Prediction | None:
        """The current prediction (None before the first solve)."""
        return self.monitor.prediction

    def _take_due(self, now_ns: int) -> None:
        # The waiting layout's turn came before ``now_ns``: solve it then, as the node would.
        schedule = self._schedule
        while schedule is not None and self._due_ns is not None and self._due_ns <= now_ns:
            due = self._due_ns
            wait = schedule.wait_s(due * 1e-9)
            if wait > 0:
                self._due_ns = due + max(1, int(wait * 1e9))
                continue
            self._due_ns = None
            schedule.started(due * 1e-9)
            self._apply(self.monitor.solve_pending(), due)

    def finish(self) -> None:
        """The bag ended: a layout still waiting for its turn is solved at it."""
        if self._due_ns is not None:
            self._take_due(self._due_ns + 10**12)

    def _apply(self, step: Step, t_ns: int) -> None:
        """What the monitor asked: problems kept, the prediction and the statuses written,
        a row per solve and per paired measurement."""
        if step.problem:
            self.result.problems.append(step.problem)
        p = self.monitor.prediction
        if step.predicted_hz is not None and p is not None:
            self.result.predictions.append((p.stamp_s, p.predicted_hz))
            if self._writer is not None:
                self._writer.write("/" + PREDICTED,
                                   {"layout": {"dim": [], "data_offset": 0},
                                    "data": list(step.predicted_hz)}, t_ns)
            self._emit("solve", t_ns)
        elif step.paired:
            self._emit("measurement", t_ns)

    def feed(self, m: BagMessage) -> None:
        """Handle one bag message."""
        if self._schedule is not None:
            self._take_due(m.log_time_ns)
        self.result.messages += 1
        self.t0_ns = m.log_time_ns if self.t0_ns is None else self.t0_ns
        kind = topic_kind(m.topic, m.type_name)
        msg, now = m.message, m.log_time_ns
        if kind in ("measured", "identified"):
            self.result.measurements += 1
        elif m.type_name == "sensor_msgs/msg/Imu":
            self.result.imu_messages += 1
        mon = self.monitor
        if kind == "parameters":
            self._apply(mon.parameters([(st.name, {kv.key: kv.value for kv in st.values})
                                        for st in msg.status]), now)
            # New parameters re-try the newest layout at once.
            self._apply(mon.solve_pending(), now)
        elif kind == "positions":
            stamp = stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
            self._apply(mon.positions(list(msg.name), list(msg.position), stamp), now)
            self.occupancy.add(stamp, self._occupied(stamp))
            if self._schedule is None:
                self._apply(mon.solve_pending(), now)
                return
            self._schedule.arrived(now * 1e-9)
            wait = self._schedule.wait_s(now * 1e-9)
            if wait > 0:
                self._due_ns = now + max(1, int(wait * 1e9))
            else:
                self._due_ns = None
                self._schedule.started(now * 1e-9)
                self._apply(mon.solve_pending(), now)
        elif kind == "identified":
            self._apply(mon.identified(msg.status, now), now)
        elif kind == "temperature":
            self._apply(mon.temperature(stamp_ns(msg.header.stamp.sec,
                                                 msg.header.stamp.nanosec),
                                        msg.temperature, msg.header.frame_id), now)
        elif kind == "measured":
            # Layouts are solved as they come (the cap's waiting one aside), so the current
            # prediction is the one of this moment (before the first, the measurement waits).
            self._apply(mon.measured(list(msg.data), now, solve_pending=False), now)

    def _occupied(self, stamp_ns: int) -> bool:
        """Whether the layout stamped ``stamp_ns``, just given to the monitor, puts any vehicle
        on the deck: from the scenario the monitor built of it. A layout it refused (a vehicle
        it cannot model yet) counts as occupied: the deck is empty only when that is known."""
        pending = self.monitor.pending
        if pending is None or pending[0] != stamp_ns:
            return True
        return bool(build_layout(pending[1]).vehicles)

    def _emit(self, event: str, t_ns: int) -> None:
        mon = self.monitor
        if mon.prediction is None:
            return
        ms = mon.meas
        if event == "measurement" and ms.assessment is not None and (
                not self.result.assessments or self.result.assessments[-1] is not ms.assessment):
            self.result.assessments.append(ms.assessment)
        t0 = t_ns if self.t0_ns is None else self.t0_ns
        self.result.rows.append(Row((t_ns - t0) * 1e-9, event,
                                    len(mon.prediction.result.vehicles_on_deck),
                                    tuple(mon.statuses(t_ns))))
        if self._writer is not None:
            # Stamped with the moment (the bag's log time), as the node stamps with its clock;
            # the layout's stamp is the solver status's layout_stamp_s.
            self._writer.write(DIAGNOSTICS, {
                "header": {"stamp": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9},
                           "frame_id": ""},
                "status": mon.diagnostics(PREFIX, self.settings.bridge_id or FULL_NAME, t_ns,
                                          solve_time=False)}, t_ns)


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
        for topic in (PREDICTED, DIAGNOSTICS):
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
