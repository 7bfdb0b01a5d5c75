"""The monitor itself, free of ROS and of any clock: messages in as plain data, what to
publish out.

One object holds the traffic state, the predictor, the latest prediction and the measurement
state machine, and decides every problem text the monitor says. The live node
(``ros.node``), its lifecycle variant (``ros.managed``), the offline replay (``replay``) and the
offline ``monitor`` command (``offline_monitor``) only convert messages to these calls and the
returned :class:`Step` back to messages, logs or rows, so they cannot drift apart.

Time is integer nanoseconds throughout (a layout's header stamp, the node's clock or a bag's
log time), passed in by the caller. A solve is split in three so that a live node can run the
costly part off its lock: :meth:`Monitor.take_pending` (the layout to solve, or None),
:meth:`Monitor.predict` (the solve; touches nothing but the job's predictor) and
:meth:`Monitor.commit` (the result taken, unless parameters changed meanwhile). The monitor
is not thread-safe: a caller with threads holds one lock around every call but ``predict``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

from bridge_modal.core.model import Scenario
from bridge_modal.core.results import ModalResult
from bridge_modal.errors import BridgeModalError
from bridge_modal.levels import Level
from bridge_modal.monitoring.compare import ModeStatus, compare, validate_measured
from bridge_modal.monitoring.diagnostics import diagnostics_report
from bridge_modal.monitoring.health import HealthMonitor
from bridge_modal.monitoring.measurement import MeasurementState
from bridge_modal.monitoring.predictor import Prediction, Predictor
from bridge_modal.monitoring.settings import MonitorSettings
from bridge_modal.monitoring.traffic import DEFAULT_GRACE_S, TrafficState

#: A parameters message with many bad statuses names this many in its problem text, then
#: counts the rest (a status line stays readable; each is logged by the traffic system).
PROBLEMS_NAMED = 3


@dataclass(frozen=True)
class Step:
    """What one input asks of the adapter.

    Attributes:
        problem: a problem the input met ("" if none), already on the monitor's status: log
            it (throttled: bad input tends to repeat).
        logs: warnings worth a log line each, once (a vehicle modelled by the default
            class, an unusual parameter value).
        predicted_hz: a new prediction to publish on ``modal/predicted_frequencies`` (Hz,
            ascending), or None.
        paired: a measurement was paired with a prediction now (the comparison changed).
        diagnostics: the status changed: publish ``/diagnostics`` now.
        wake: a layout waits for the solver.
    """

    problem: str = ""
    logs: tuple[str, ...] = ()
    predicted_hz: tuple[float, ...] | None = None
    paired: bool = False
    diagnostics: bool = False
    wake: bool = False


@dataclass(frozen=True)
class SolveJob:
    """A layout to solve: its stamp (integer ns), its scenario, and the traffic state and
    predictor it was built with (a job built before a parameter change is dropped)."""

    stamp_ns: int
    scenario: Scenario
    traffic: TrafficState
    predictor: Predictor


@dataclass(frozen=True)
class Solved:
    """A job's solve: the loaded frequencies (Hz, ascending) and the modal result, or the
    problem that stopped it."""

    job: SolveJob
    predicted_hz: tuple[float, ...] = ()
    result: ModalResult | None = None
    error: str = ""


class Monitor:
    """The monitor's state and logic (see the module's text); ``health``: the alarm side
    (None: no baseline)."""

    def __init__(self, settings: MonitorSettings, health: HealthMonitor | None = None):
        self.settings = settings
        self.meas = MeasurementState(settings, health)
        self.traffic = self._new_traffic(settings)
        self.predictor = Predictor(settings.bridge, settings.modes)
        self.prediction: Prediction | None = None
        #: The layout waiting for the solver: (stamp ns, scenario), the newest only.
        self.pending: tuple[int, Scenario] | None = None
        #: The newest layout received, good or not: (names, positions m, stamp ns). Kept so
        #: that parameters that arrive later re-try it.
        self.last_layout: tuple[list[str], list[float], int] | None = None
        #: Solves taken (predictions made).
        self.solves = 0

    @staticmethod
    def _new_traffic(settings: MonitorSettings) -> TrafficState:
        return TrafficState(settings.bridge, settings.classes, settings.default_vehicle_class,
                            settings.position_tolerance_m)

    # ---- inputs ------------------------------------------------------------------------
    def report(self, level: str, text: str, source: str = "") -> Step:
        """An input problem (``level`` "WARN" or "ERROR") from ``source``: on the status until
        good data of its kind (see ``MeasurementState.report``)."""
        self.meas.report(level, text, source)
        return Step(problem=text, diagnostics=True)

    def positions(self, names: Sequence[str], positions_m: Sequence[float],
                  stamp_ns: int) -> Step:
        """A ``traffic/vehicle_positions`` layout (vehicle ids, wheel-1 x in m, the header
        stamp in ns): the pending layout, unless it is invalid (then reported, and the last
        good prediction stays)."""
        self.last_layout = (list(names), list(positions_m), int(stamp_ns))
        stamp_s = stamp_ns * 1e-9
        try:
            scenario = self.traffic.scenario(names, positions_m, stamp_s)
        except BridgeModalError as exc:
            return self.report("WARN", f"vehicle positions dropped: {exc}", "positions")
        self.meas.good("positions")
        self.pending = (int(stamp_ns), scenario)
        # One line per vehicle: a truck modelled as a car is a wrong prediction.
        logs = tuple(f"vehicle {vid!r}: no parameters received in the {DEFAULT_GRACE_S:g} s "
                     f"since it appeared; modelled as default_vehicle_class "
                     f"{self.settings.default_vehicle_class!r} until they come"
                     for vid in self.traffic.take_new_defaults(stamp_s))
        note = self.traffic.stamp_note
        if note:
            step = self.report("WARN", f"vehicle positions: {note}", "positions")
            return Step(problem=step.problem, logs=logs, diagnostics=True, wake=True)
        return Step(logs=logs, wake=True)

    def parameters(self, statuses: Sequence[tuple[str, Mapping[str, str]]]) -> Step:
        """A ``traffic/vehicle_parameters`` announcement: (vehicle id, key/value strings) per
        status. Good statuses are kept even when others are bad; the newest layout is
        re-tried with them."""
        problems = []
        stamp_s = self.last_layout[2] * 1e-9 if self.last_layout else None
        for vid, values in statuses:
            try:
                self.traffic.update_parameters(vid, values, stamp_s)
            except BridgeModalError as exc:
                problems.append(str(exc))
        wake = self.requeue()
        logs, self.traffic.unusual = tuple(self.traffic.unusual), []
        if not problems:
            self.meas.good("parameters")
            return Step(logs=logs, wake=wake)
        more = len(problems) - PROBLEMS_NAMED
        step = self.report("WARN", "vehicle parameters dropped: " + "; ".join(
            problems[:PROBLEMS_NAMED]) + (f" (+{more} more)" if more > 0 else ""), "parameters")
        return Step(problem=step.problem, logs=logs, diagnostics=True, wake=wake)

    def requeue(self) -> bool:
        """Make the newest layout pending again (new parameters or settings); whether it
        could be (a layout still invalid stays reported as it was)."""
        if self.last_layout is None:
            return False
        names, positions, stamp = self.last_layout
        try:
            self.pending = (stamp, self.traffic.scenario(names, positions))
        except BridgeModalError:
            return False
        return True

    def measured(self, values: Sequence[float], now_ns: int,
                 solve_pending: bool | None = None) -> Step:
        """A plain ``modal/measured_frequencies`` array (Hz) at ``now_ns``: paired with the
        prediction of its moment, or waiting for the pending solve that covers it
        (``solve_pending``: whether one is coming; by default, whether a layout is pending)."""
        try:
            f = validate_measured(values)
        except BridgeModalError as exc:
            return self.report("WARN", f"measured frequencies dropped: {exc}", "measured")
        self.meas.good("measured")
        layout_s = self.last_layout[2] * 1e-9 if self.last_layout else None
        if solve_pending is None:
            solve_pending = self.pending is not None
        paired = self.meas.plain(f, now_ns * 1e-9, layout_s, self.prediction,
                                 solve_pending=solve_pending)
        # The pending layout may now be urgent (a measurement waits for it).
        return Step(paired=paired, diagnostics=paired, wake=True)

    def identified(self, statuses: Sequence, now_ns: int) -> Step:
        """An identifier's ``modal/identified_modes`` statuses at ``now_ns``: judged over
        their window at once (a window heard twice is judged once)."""
        try:
            covered = self.meas.identified(statuses, now_ns * 1e-9,
                                           self.predictor.bare_shapes_at)
        except BridgeModalError as exc:
            return self.report("WARN", f"identified modes dropped: {exc}", "identified")
        if covered is None:
            return Step()               # a window judged already
        if not covered:
            return self.report("WARN", "identified modes: no prediction covers their window",
                               "identified")
        self.meas.good("identified")
        return Step(paired=True, diagnostics=True)

    def temperature(self, stamp_ns: int, value_c: float, sensor: str = "") -> Step:
        """An ``environment/temperature`` reading (header stamp ns, °C, the sensor's
        frame_id)."""
        try:
            self.meas.temperature(stamp_ns * 1e-9, float(value_c), sensor)
        except (BridgeModalError, TypeError, ValueError) as exc:
            return self.report("WARN", f"temperature dropped: {exc}", "temperature")
        self.meas.good("temperature")
        return Step()

    # ---- solving -----------------------------------------------------------------------
    def take_pending(self) -> SolveJob | None:
        """The pending layout as a job, or None: none pending, or it did not change from the
        layout solved last (the current prediction then covers it)."""
        if self.pending is None:
            return None
        stamp, scenario = self.pending
        self.pending = None
        if not self.traffic.changed(scenario):
            self.meas.solved_covers(self.prediction, stamp * 1e-9)
            return None
        return SolveJob(stamp, scenario, self.traffic, self.predictor)

    @staticmethod
    def predict(job: SolveJob) -> Solved:
        """Solve ``job`` (no lock needed: it touches only the job's predictor). A failure of
        any kind is the answer's ``error``, never raised: the monitor must outlive it."""
        try:
            predicted, result = job.predictor.predict(job.scenario)
        except BridgeModalError as exc:
            return Solved(job, error=f"solve failed: {exc}")
        except Exception as exc:  # noqa: BLE001 - a numerical failure must not stop the monitor
            return Solved(job, error=f"solve failed ({type(exc).__name__}): {exc}")
        return Solved(job, predicted, result)

    def commit(self, solved: Solved, solve_time_s: float = 0.0) -> Step:
        """Take a solve: the new prediction (``solve_time_s``: how long it took, wall clock,
        0 where replays must repeat exactly), or its error reported (the last good
        prediction stays). A job built before the parameters or settings changed is
        dropped (its layout is pending again)."""
        if solved.error:
            return self.report("ERROR", solved.error, "solve")
        job = solved.job
        if job.traffic is not self.traffic or solved.result is None:
            return Step()
        self.traffic.mark_solved(job.scenario)
        self.prediction = Prediction(job.stamp_ns, solved.predicted_hz, job.predictor.bare_hz,
                                     solved.result, solve_time_s)
        paired = self.meas.solved(self.prediction)
        self.solves += 1
        return Step(predicted_hz=solved.predicted_hz, paired=paired, diagnostics=True)

    def solve_pending(self) -> Step:
        """Solve the pending layout now, in line (an offline caller with no threads)."""
        job = self.take_pending()
        return Step() if job is None else self.commit(self.predict(job))

    # ---- settings ----------------------------------------------------------------------
    def with_settings(self, settings: MonitorSettings) -> None:
        """New parameters: traffic and predictor rebuilt for them (announced vehicles kept),
        the measurement state carried over, the newest layout pending again."""
        params = self.traffic.params
        self.settings = settings
        self.traffic = self._new_traffic(settings)
        self.traffic.params.update(params)
        self.predictor = Predictor(settings.bridge, settings.modes)
        self.meas = self.meas.with_settings(settings)
        self.requeue()

    # ---- outputs -----------------------------------------------------------------------
    def statuses(self, now_ns: int) -> list[ModeStatus]:
        """Each predicted mode graded against the last measurement, at ``now_ns``."""
        if self.prediction is None:
            return []
        s, p, m = self.settings, self.prediction, self.meas
        return compare(p.predicted_hz, p.bare_hz, m.measured_hz, m.age_s(now_ns * 1e-9),
                       warn_percent=s.warn_deviation_percent,
                       error_percent=s.error_deviation_percent,
                       timeout_s=s.measurement_timeout_s,
                       compared_hz=m.compared_hz, matched=m.matched)

    def diagnostics(self, name: str, hardware_id: str, now_ns: int,
                    problems: Sequence[tuple[int, str]] = (), solve_time: bool = True
                    ) -> list[dict]:
        """The ``/diagnostics`` statuses at ``now_ns`` (as plain dicts; ``name``: their
        prefix, the node's name). ``problems``: the adapter's own (level, text), shown
        before the input's (a recording that failed, a name taken twice); the worst level
        stands. ``solve_time``: report the solve's wall time (not in replays)."""
        m = self.meas
        problem, level = m.problem, m.problem_level
        for lvl, text in reversed(problems):
            problem = "; ".join(p for p in (text, problem) if p)
            level = max(level, Level(lvl))
        return diagnostics_report(
            name, self.prediction, self.settings, m.measured_hz, m.age_s(now_ns * 1e-9),
            compared_hz=m.compared_hz, hardware_id=hardware_id, problem=problem,
            problem_level=level, solve_time=solve_time, window=m.window, matched=m.matched,
            health=m.health, assessment=m.assessment, defaulted=tuple(self.traffic.defaulted),
            spans=m.spans)
