"""Predictions over time: their time-weighted means over an identification window."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from bridge_modal.monitoring.settings import MonitorSettings


#: At most this many predictions are kept (a bound on memory whatever the solve rate).
MAX_HISTORY = 200_000


@dataclass(frozen=True)
class WindowStats:
    """The prediction over a measurement window [start_s, end_s] (stamp time, s).

    Each prediction holds from its layout's stamp until the next one's (the layout is the
    traffic until the next report); the window's statistics weight each by the time it held,
    or — when the identifier sent the window's excitation profile — by the response energy
    during it (OMA sees the moments the deck rang hardest: ``oma/excitation.py``).

    Attributes:
        start_s, end_s: the window.
        mean_hz, min_hz, max_hz, std_hz: per mode, the weighted mean, the extremes and the
            weighted standard deviation of the predicted loaded frequency (Hz).
        coverage: the fraction of the window that predictions cover (0 before the first).
        layouts: predictions that held during the window.
        weighting: "time" or "excitation".
    """

    start_s: float
    end_s: float
    mean_hz: tuple[float, ...]
    min_hz: tuple[float, ...]
    max_hz: tuple[float, ...]
    std_hz: tuple[float, ...]
    coverage: float
    layouts: int
    weighting: str = "time"


class PredictionHistory:
    """The predictions of the last ``keep_s`` seconds (stamp time), for window comparisons.

    Times are passed in; nothing here reads a clock. Memory is bounded by ``keep_s`` and
    :data:`MAX_HISTORY` entries.
    """

    def __init__(self, keep_s: float):
        self.keep_s = float(keep_s)
        self._t: deque[float] = deque()
        self._f: deque[tuple[float, ...]] = deque()

    def __len__(self) -> int:
        return len(self._t)

    def add(self, stamp_s: float, predicted_hz: Sequence[float]) -> None:
        """Record the prediction for the layout stamped ``stamp_s`` (s); out-of-order stamps
        (older than the newest) are ignored. O(1) amortised."""
        if self._t and stamp_s < self._t[-1]:
            return
        if self._t and stamp_s == self._t[-1]:
            self._f[-1] = tuple(predicted_hz)
            return
        self._t.append(float(stamp_s))
        self._f.append(tuple(float(f) for f in predicted_hz))
        # Keep the newest prediction at or before the horizon: it holds into the horizon.
        horizon = self._t[-1] - self.keep_s
        while len(self._t) >= 2 and self._t[1] <= horizon:
            self._t.popleft()
            self._f.popleft()
        while len(self._t) > MAX_HISTORY:
            self._t.popleft()
            self._f.popleft()

    def window(self, start_s: float, end_s: float,
               weights: tuple[float, Sequence[float]] | None = None) -> WindowStats | None:
        """Statistics of the prediction over [start_s, end_s] (s), or None if no prediction
        held during it. A zero-length window is the prediction of that instant. ``weights``:
        (block s, values) — a piecewise-constant weight from ``start_s`` (the response's mean
        square per block); time beyond the last block weighs like the last block."""
        if not self._t or end_s < self._t[0]:
            return None
        t = np.fromiter(self._t, dtype=float, count=len(self._t))
        F = np.array(self._f)
        if end_s <= start_s:
            k = int(np.searchsorted(t, end_s, side="right")) - 1
            f = tuple(float(v) for v in F[k])
            return WindowStats(start_s, end_s, f, f, f, (0.0,) * len(f), 1.0, 1)
        lo = max(start_s, t[0])
        first = int(np.searchsorted(t, lo, side="right")) - 1
        last = int(np.searchsorted(t, end_s, side="right")) - 1
        edges = np.concatenate([[lo], t[first + 1:last + 1], [end_s]])
        w = np.diff(edges)
        Fw = F[first:last + 1]
        total = float(w.sum())
        if weights is not None and total > 0:
            return self._weighted(start_s, end_s, t, F, lo, first, total, weights)
        if total <= 0:
            f = tuple(float(v) for v in Fw[-1])
            return WindowStats(start_s, end_s, f, f, f, (0.0,) * len(f), 0.0, 1)
        mean = (w[:, None] * Fw).sum(axis=0) / total
        var = (w[:, None] * (Fw - mean) ** 2).sum(axis=0) / total
        tup = lambda a: tuple(float(v) for v in a)  # noqa: E731
        return WindowStats(start_s, end_s, tup(mean), tup(Fw.min(axis=0)), tup(Fw.max(axis=0)),
                           tup(np.sqrt(np.maximum(var, 0.0))), total / (end_s - start_s),
                           int(Fw.shape[0]))

    @staticmethod
    def _weighted(start_s, end_s, t, F, lo, first, total, weights) -> WindowStats:
        block, values = float(weights[0]), np.asarray(weights[1], float)
        # Segments: every change of prediction and every block edge inside [lo, end_s].
        cuts = start_s + block * np.arange(1, values.size)
        edges = np.unique(np.concatenate([[lo, end_s], t[(t > lo) & (t < end_s)],
                                          cuts[(cuts > lo) & (cuts < end_s)]]))
        mid = 0.5 * (edges[:-1] + edges[1:])
        dur = np.diff(edges)
        k = np.searchsorted(t, mid, side="right") - 1
        b = np.clip(((mid - start_s) // block).astype(int), 0, values.size - 1)
        w = dur * values[b]
        Fw = F[k]
        if not w.sum() > 0:
            w = dur
        mean = (w[:, None] * Fw).sum(axis=0) / w.sum()
        var = (w[:, None] * (Fw - mean) ** 2).sum(axis=0) / w.sum()
        held = F[first:k[-1] + 1]
        tup = lambda a: tuple(float(v) for v in a)  # noqa: E731
        return WindowStats(start_s, end_s, tup(mean), tup(held.min(axis=0)),
                           tup(held.max(axis=0)), tup(np.sqrt(np.maximum(var, 0.0))),
                           total / (end_s - start_s), int(held.shape[0]), "excitation")


class WindowedMeasurements:
    """Which prediction a windowed measurement is compared with; shared by the node and the
    offline replay (times passed in, stamp time in s).

    A measurement from the identifier's stamped output (``modal/identified_modes``) carries its
    window; a plain array (``modal/measured_frequencies``) covers ``measurement_window_s``
    before the newest layout's stamp when that parameter is > 0 (0: the old instantaneous
    comparison, handled by the caller). While stamped measurements keep arriving (within
    ``measurement_timeout_s``), plain arrays are their duplicates and are ignored.
    """

    KEEP_S = 3600.0

    def __init__(self, settings: MonitorSettings):
        self.settings = settings
        self.history = PredictionHistory(max(self.KEEP_S, 1.5 * settings.measurement_window_s))
        self._stamped_at: float | None = None

    def predicted(self, stamp_s: float, predicted_hz: Sequence[float]) -> None:
        """A solve of the layout stamped ``stamp_s`` (s)."""
        self.history.add(stamp_s, predicted_hz)

    def plain_is_windowed(self, now_s: float) -> bool:
        """Whether a plain array arriving at ``now_s`` is judged over a window (else it is
        compared instantaneously by the caller)."""
        return self.settings.measurement_window_s > 0 or self._recent(now_s)

    def _recent(self, now_s: float) -> bool:
        return self._stamped_at is not None and \
            now_s - self._stamped_at <= self.settings.measurement_timeout_s

    def plain(self, layout_stamp_s: float, now_s: float) -> WindowStats | None:
        """The window of a plain array (None: ignore it — a duplicate of stamped output, or
        no prediction covers its window yet)."""
        if self._recent(now_s):
            return None
        T = self.settings.measurement_window_s
        return self.history.window(layout_stamp_s - T, layout_stamp_s)

    def stamped(self, start_s: float, end_s: float, now_s: float,
                weights: tuple[float, Sequence[float]] | None = None) -> WindowStats | None:
        """The window of an identified-modes message (None if no prediction covers it);
        ``weights``: its excitation profile (see :meth:`PredictionHistory.window`)."""
        self._stamped_at = now_s
        return self.history.window(start_s, end_s, weights)
