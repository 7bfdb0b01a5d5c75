"""The monitor's measurement side: measured or identified frequencies paired with the
prediction of their moment or window, judged against the baseline, kept in the history."""

from __future__ import annotations

import math
from collections import deque
from typing import Sequence

import numpy as np

from bridge_modal.io.history import HistoryWriter
from bridge_modal.io.identified import parse_identified
from bridge_modal.levels import Level
from bridge_modal.monitoring.compare import compare, validate_measured
from bridge_modal.monitoring.health import Assessment, HealthMonitor
from bridge_modal.monitoring.locator import SpanEstimate, SpanTracker
from bridge_modal.monitoring.predictor import Prediction
from bridge_modal.monitoring.settings import MonitorSettings
from bridge_modal.monitoring.temperature import TemperatureHistory
from bridge_modal.monitoring.windows import WindowedMeasurements, WindowStats
from bridge_modal.oma.tracking import match_modes


class MeasurementState:
    """The monitor's measurement side, one state machine for the node and the offline replay
    (times passed in: the node's clock or a bag's log time, s).

    * a plain measured array is judged against the layout of its moment: the newest layout
      received (stamp ``layout_s``). If that layout is not solved yet it *waits* for the solve
      that covers it (:meth:`solved`); until then the previous comparison stands. With
      ``measurement_window_s`` > 0, or while stamped windows arrive, it is judged over its
      window instead (:class:`WindowedMeasurements`);
    * an identified-modes message is judged over its own window at once;
    * the last input problem (text, level) stands until good data of its kind arrives (or,
      for traffic input and the solver, the next good solve).

    Attributes:
        measured_hz, measured_at_s: the last paired measurement and when it arrived.
        compared_hz: the prediction it is judged against (instant or window mean).
        window: its window's statistics (None for an instantaneous comparison).
        problem, problem_level: the last input problem ("" / OK when none).
    """

    def __init__(self, settings: MonitorSettings, health: HealthMonitor | None = None):
        self.settings = settings
        self.windows = WindowedMeasurements(settings)
        # The alarm side (None: no baseline_file) and the temperatures it needs.
        self.health = health
        self.temperatures = TemperatureHistory(settings.temperature_timeout_s)
        self.assessment: Assessment | None = None
        self.bare_hz: tuple[float, ...] | None = None
        self.measured_hz: np.ndarray | None = None
        self.measured_at_s = -math.inf
        self.compared_hz: tuple[float, ...] | None = None
        self.window: WindowStats | None = None
        self.matched: list | None = None
        self.waiting: tuple[np.ndarray, float, float] | None = None
        self.problem, self.problem_level = "", Level.OK
        self.problem_source = ""
        # Where and how much: each span's EI change from the judged windows (made at the
        # first window; sensitivities need the bridge only).
        self.spans: SpanTracker | None = None
        # The identified windows judged lately (start ns, end ns, frequencies): a window that
        # comes again (a latched history, a second subscription) is judged once.
        self._judged: deque = deque(maxlen=64)
        # Where each judged window is kept (``io.history.HistoryWriter``; None: nowhere).
        self.history: HistoryWriter | None = None

    def age_s(self, now_s: float) -> float:
        """Age of the last paired measurement (s; inf before the first)."""
        return now_s - self.measured_at_s

    def waits_for(self, layout_s: float) -> bool:
        """Whether a measurement waits for the solve of the layout stamped ``layout_s``."""
        return self.waiting is not None and self.waiting[2] == layout_s

    def _pair(self, f, now_s: float, compared, window, matched=None, shapes=None,
              positions_m: Sequence[float] = ()) -> None:
        self.measured_hz, self.measured_at_s = f, now_s
        self.compared_hz, self.window = tuple(compared), window
        self.matched = matched
        self.waiting = None
        if window is None or self.bare_hz is None:
            return
        statuses = self._statuses()
        comp = np.array([m.compensated_hz for m in statuses])
        temperature = self.temperatures.window(window.start_s, window.end_s)
        if self.health is not None:
            self.assessment = self.health.assess(window.end_s, comp, temperature)
        if self.spans is None:
            self.spans = SpanTracker(self.settings.bridge, self.settings.modes)
        a, h = self.assessment, self.health
        judged = h is not None and h.baseline is not None and a is not None and \
            a.end_s == window.end_s and a.state == "MONITORING"
        self.spans.window(window.start_s, window.end_s, comp, self.bare_hz,
                          h.baseline if judged and h is not None else None,
                          a.expected_hz if judged and a is not None else None,
                          shapes, positions_m)
        if self.history is not None:
            # The evidence kept (io.history): a store that fails is reported, and keeps what
            # it could not write for the next window; the monitoring goes on.
            problem = self.history.write(
                window.start_s, window.end_s,
                temperature.mean_c if temperature is not None else math.nan,
                [m.measured_hz for m in statuses], list(self.compared_hz), list(self.bare_hz),
                list(comp), a if a is not None and a.end_s == window.end_s else None,
                self.spans.last if self.spans.last is not None and
                self.spans.last.end_s == window.end_s else None, shapes, positions_m)
            if problem:
                self.report("WARN", problem, "history")
            else:
                self.good("history")

    def resume(self, table) -> int:
        """Take up the evidence a window history kept (``io.history.HistoryTable``, read
        back at start): its windows, in time order, feed the span locator as they did when
        judged — against the baseline where the window was judged in MONITORING (its
        expectation then: compensated − residual; the current baseline's covariance), else
        against the bare model, with the shapes it kept — so a restart continues the per-span
        estimate instead of starting it again. A window judged again later (a recording replayed over the same
        time) is not counted twice: the locator skips windows before its last. Returns the
        windows the locator holds."""
        n = len(table.end_s)
        if n == 0 or table.bare_hz is None:
            return 0
        if self.spans is None:
            self.spans = SpanTracker(self.settings.bridge, self.settings.modes)
        baseline = self.health.baseline if self.health is not None else None
        m = self.settings.modes

        def row(a: np.ndarray, i: int) -> np.ndarray:
            out = np.full(m, np.nan)
            k = min(m, a.shape[1])
            out[:k] = a[i, :k]
            return out

        for i in range(n):
            comp = row(table.frequency_hz, i)
            judged = baseline is not None and i < len(table.state) and \
                table.state[i] == "MONITORING"
            sh = table.shapes[i] if i < len(table.shapes) else None
            self.spans.window(float(table.start_s[i]), float(table.end_s[i]), comp,
                              row(table.bare_hz, i), baseline if judged else None,
                              comp - row(table.residual_hz, i) if judged else None,
                              sh, table.shape_positions_m[i] if sh is not None else ())
        return self.spans.locator.windows if self.spans.locator is not None else 0

    @property
    def span_estimate(self) -> SpanEstimate | None:
        """The latest per-span estimate (None before the first judged window)."""
        return self.spans.last if self.spans is not None else None

    def _statuses(self) -> list:
        s = self.settings
        if self.compared_hz is None or self.bare_hz is None:
            return []                   # nothing paired yet
        return compare(self.compared_hz, self.bare_hz, self.measured_hz, 0.0,
                       warn_percent=s.warn_deviation_percent,
                       error_percent=s.error_deviation_percent, timeout_s=math.inf,
                       matched=self.matched)

    def compensated(self) -> np.ndarray:
        """The last paired measurement's traffic-compensated frequency per bare mode (Hz:
        measured × bare ÷ compared; NaN where no mode matched or it was traffic-split)."""
        return np.array([m.compensated_hz for m in self._statuses()])

    def temperature(self, stamp_s: float, value_c: float, sensor: str = "") -> None:
        """A temperature reading (stamp s, °C); BridgeModalError (nothing kept) if it is not
        finite, implausible or out of order."""
        self.temperatures.add(stamp_s, value_c, sensor)

    def plain(self, f: np.ndarray, now_s: float, layout_s: float | None,
              prediction: "Prediction | None", solve_pending: bool) -> bool:
        """A plain measured array arrived at ``now_s``; whether the comparison changed now."""
        if self.windows.plain_is_windowed(now_s):
            stats = None if layout_s is None else self.windows.plain(layout_s, now_s)
            if stats is not None:
                self._pair(f, now_s, stats.mean_hz, stats)
            return stats is not None
        self.waiting = (f, now_s, -math.inf if layout_s is None else layout_s)
        # Nothing pending: the newest layout is the one last solved (or left unchanged), so
        # the current prediction is the one of this moment.
        return not solve_pending and self.solved_covers(prediction, self.waiting[2])

    def solved_covers(self, prediction: "Prediction | None",
                      layout_s: float | None = None) -> bool:
        """Pair the waiting measurement with ``prediction`` if that covers its layout (the
        prediction's own, or ``layout_s`` when a newer layout left it unchanged); whether it
        did."""
        if self.waiting is None or prediction is None:
            return False
        stamp = prediction.stamp_s if layout_s is None else layout_s
        if stamp < self.waiting[2]:
            return False
        f, at, _ = self.waiting
        self._pair(f, at, prediction.predicted_hz, None)
        return True

    def solved(self, prediction: "Prediction") -> bool:
        """A new prediction: into the window history; pairs a waiting measurement it covers."""
        self.windows.predicted(prediction.stamp_s, prediction.predicted_hz)
        self.bare_hz = tuple(prediction.bare_hz)
        if self.problem_source in ("", "positions", "parameters", "solve"):
            self.problem, self.problem_level, self.problem_source = "", Level.OK, ""
        return self.solved_covers(prediction)

    def stamped(self, f: np.ndarray, start_s: float, end_s: float, now_s: float,
                modes: Sequence = (), positions_m: Sequence[float] = (),
                shapes_at=None, weights=None, empty_deck: bool = False) -> bool:
        """An identified window [start_s, end_s] arrived; whether a prediction covers it.
        With the modes' shapes at ``positions_m`` and ``shapes_at`` (positions → predicted deck
        shapes, (sensors, modes)), each mode's counterpart is chosen by the model
        (``oma.tracking.match_modes``), else by the nearest frequency; identified from the
        empty deck alone (``empty_deck``), the counterparts' shapes go to the span locator."""
        stats = self.windows.stamped(start_s, end_s, now_s, weights)
        if stats is not None:
            matched, shapes = None, None
            if modes and len(positions_m) >= 2 and shapes_at is not None:
                matched = match_modes(modes, stats.mean_hz, shapes_at(positions_m))
                if empty_deck:
                    shapes = matched_shapes(modes, matched, len(positions_m),
                                            self.settings.modes)
            self._pair(f, now_s, stats.mean_hz, stats, matched, shapes, positions_m)
        return stats is not None

    def identified(self, statuses: Sequence, now_s: float, shapes_at=None) -> bool | None:
        """An identifier's ``modal/identified_modes`` message (its statuses) arrived at
        ``now_s``: judged over its window (see :meth:`stamped`); whether a prediction covers
        it, or None when this window was judged already (it came again: ignored). Raises
        BridgeModalError, changing nothing, if the message is malformed."""
        win = parse_identified(statuses)
        f = validate_measured(win.frequencies_hz)
        key = (win.start_ns, win.end_ns, tuple(float(x) for x in f))
        if key in self._judged:
            return None                # the same window again (heard on two subscriptions)
        self._judged.append(key)
        return self.stamped(f, win.start_ns * 1e-9, win.end_ns * 1e-9, now_s, win.modes,
                            win.positions_m, shapes_at, win.weights, win.empty_deck)

    def report(self, level: str, text: str, source: str = "") -> None:
        """An input problem (WARN or ERROR) from ``source`` ("positions", "parameters",
        "measured", "identified", "temperature", "solve"). It stands until good data of the
        same source arrives (:meth:`good`), or — for the traffic inputs and the solver — the
        next good solve."""
        self.problem, self.problem_level, self.problem_source = text, Level[level], source

    def good(self, source: str) -> None:
        """Good data from ``source`` arrived: its standing problem, if any, is cleared."""
        if self.problem and self.problem_source == source:
            self.problem, self.problem_level, self.problem_source = "", Level.OK, ""

    def with_settings(self, settings: MonitorSettings) -> "MeasurementState":
        """The same state under new parameters (history and last measurement kept)."""
        health = self.health
        if health is not None and settings.health.baseline_file:
            health = health.with_settings(settings.health)
        new = MeasurementState(settings, health if settings.health.baseline_file else None)
        new.windows.history = self.windows.history
        new.temperatures = self.temperatures.with_timeout(settings.temperature_timeout_s)
        new.assessment, new.bare_hz = self.assessment, self.bare_hz
        new.measured_hz, new.measured_at_s = self.measured_hz, self.measured_at_s
        new.compared_hz, new.window, new.waiting = self.compared_hz, self.window, self.waiting
        new.matched = self.matched
        new._judged = self._judged
        new.history = self.history
        new.problem, new.problem_level = self.problem, self.problem_level
        new.problem_source = self.problem_source
        if self.spans is not None and self.spans.bridge == settings.bridge and \
                self.spans.modes == settings.modes:
            new.spans = self.spans          # the same bridge: the evidence stands
        return new


def matched_shapes(modes: Sequence, matched: Sequence, sensors: int, count: int
                   ) -> np.ndarray:
    """The shapes of the counterparts ``matched`` (``oma.tracking.Match`` per bare mode) among
    the identified ``modes``, (sensors, count): a column of NaN where a bare mode has none."""
    out = np.full((sensors, count), np.nan)
    for k, mt in enumerate(matched[:count]):
        if mt.index >= 0:
            out[:, k] = np.asarray(modes[mt.index].shape, float)
    return out
