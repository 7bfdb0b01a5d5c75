"""When the solver takes the pending layout: the solve-rate cap, in phase with the input."""

from __future__ import annotations

import math

import numpy as np


class SolveSchedule:
    """When the solver takes the pending layout: the rate cap, in phase with the input.

    At most ``max_rate_hz`` solves start per second. Once the interval since the last start
    has passed, a pending layout that arrived less than :attr:`FRESH` input periods ago is
    solved at once. An older one is about to be superseded — traffic systems publish layouts
    periodically — so its successor is awaited, until the successor's due time plus
    :attr:`SLACK` periods at most, and then the newest layout is solved. Solving the stale
    layout instead would publish, at the same CPU cost, a prediction for a moment that is
    already a period old. A layout a measurement waits for is solved without waiting (the
    measurement is judged against its own moment). A layout without successor (the end of a
    burst) waits at most 1 + SLACK periods; with no period known yet (fewer than two arrivals)
    nothing waits.
    The input period is the median of the last :attr:`HISTORY` arrival intervals.

    Times are seconds on any monotonic clock, passed in (this class never reads a clock).
    """

    FRESH = 0.25
    SLACK = 0.25
    HISTORY = 16

    def __init__(self, max_rate_hz: float):
        self.max_rate_hz = float(max_rate_hz)
        self._intervals: list[float] = []
        self._arrival: float | None = None
        self._last_start = -math.inf

    @property
    def period_s(self) -> float | None:
        """The input period (s), or None before two periodic arrivals."""
        if not self._intervals:
            return None
        return float(np.median(self._intervals))

    def arrived(self, now_s: float, periodic: bool = True) -> None:
        """A layout arrived at ``now_s``; ``periodic`` False for one that is not part of the
        input stream (a layout re-tried after new vehicle parameters)."""
        if periodic and self._arrival is not None and now_s > self._arrival:
            self._intervals.append(now_s - self._arrival)
            del self._intervals[:-self.HISTORY]
        self._arrival = now_s

    def wait_s(self, now_s: float, urgent: bool = False) -> float:
        """How long (s) to wait before taking the pending layout; 0: take it now. ``urgent``:
        the pending layout must not be superseded (a measurement waits for it), so only the
        cap applies."""
        left = self._last_start + 1.0 / self.max_rate_hz - now_s
        if left > 0:
            return left
        period = self.period_s
        if urgent or period is None or self._arrival is None or \
                now_s - self._arrival <= self.FRESH * period:
            return 0.0
        return max(self._arrival + (1.0 + self.SLACK) * period - now_s, 0.0)

    def started(self, now_s: float) -> None:
        """A solve started at ``now_s``."""
        self._last_start = now_s
