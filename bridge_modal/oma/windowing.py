"""From streams of sensor samples to identification windows (pure; time passed in).

Each sensor's samples (stamp in ns since the epoch, value) go into a bounded buffer. Windows
are laid in stamp time: the first ends ``window_s`` after the first sample, each next one
``step_s`` later. A window is ready when every sensor that is still reporting has samples past
its end (or, for one that stopped, when the others are ``silence_s`` past it). Each sensor's
samples in the window are checked and put on the common grid ``end − window_s + k/fs`` by
linear interpolation (sensors are not sampled in lockstep):

* a sensor with no samples in the window, or constant values: **silent**;
* NaN or infinite values: **not finite**;
* a median sample interval off the expected rate by more than 2 %: **rate mismatch**;
* gaps (intervals over 1.5 samples) adding up to more than ``max_gap_fraction`` of the window.

A sensor failing a check is left out of that window, with a problem text naming it; the
window is identified from the others (at least ``min_sensors``). Memory is bounded: each buffer
holds at most ``(window_s + step_s)·fs·1.5`` samples.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

NS = 1_000_000_000


@dataclass(frozen=True)
class Window:
    """One window ready to identify.

    Attributes:
        start_ns, end_ns: its span (ns since the epoch).
        acc: samples on the common grid, (samples, sensors used).
        sensors: the sensors used, in column order.
        problems: one text per sensor left out or questionable.
    """

    start_ns: int
    end_ns: int
    acc: np.ndarray
    sensors: tuple[str, ...]
    problems: tuple[str, ...]


class WindowAssembler:
    """Buffers per sensor and the window schedule.

    Args:
        sensors: sensor names, in the order their columns should have.
        sample_rate_hz: the rate the sensors should sample at (Hz).
        window_s: window length (s).
        step_s: time between window ends (s); window_s·(1 − overlap).
        silence_s: a sensor silent this long past a window's end is given up for it (s).
        max_gap_fraction: at most this share of a window may be missing for a sensor.
        min_sensors: fewer usable sensors than this: the window is skipped.
    """

    def __init__(self, sensors: list[str], sample_rate_hz: float, window_s: float,
                 step_s: float, silence_s: float = 10.0, max_gap_fraction: float = 0.02,
                 min_sensors: int = 1):
        self.sensors = list(sensors)
        self.fs = float(sample_rate_hz)
        self.window_ns = int(round(window_s * NS))
        self.step_ns = int(round(step_s * NS))
        self.silence_ns = int(round(silence_s * NS))
        self.max_gap = float(max_gap_fraction)
        self.min_sensors = int(min_sensors)
        cap = int((window_s + step_s) * self.fs * 1.5) + 16
        self._t: dict[str, deque[int]] = {s: deque(maxlen=cap) for s in sensors}
        self._v: dict[str, deque[float]] = {s: deque(maxlen=cap) for s in sensors}
        self._next_end: int | None = None
        self.skipped: list[str] = []
        # Samples dropped because their stamp was not after the sensor's newest, since the
        # last window was assembled: named when they spoil a window.
        self._backwards = {s: 0 for s in sensors}

    def add(self, sensor: str, stamp_ns: int, value: float) -> None:
        """One sample of ``sensor``; samples older than the sensor's newest are dropped (a
        sensor replaying old data would otherwise corrupt its window)."""
        t = self._t[sensor]
        if t and stamp_ns <= t[-1]:
            self._backwards[sensor] += 1
            return
        t.append(int(stamp_ns))
        self._v[sensor].append(float(value))
        if self._next_end is None:
            self._next_end = int(stamp_ns) + self.window_ns

    @property
    def next_end_ns(self) -> int | None:
        """End of the next window (ns), once any sample arrived."""
        return self._next_end

    def ready(self) -> list[Window]:
        """Every window that is complete now (usually none or one), in order; windows with too
        few usable sensors are skipped (their reason appended to :attr:`skipped`)."""
        out = []
        while self._next_end is not None:
            end = self._next_end
            newest = {s: (self._t[s][-1] if self._t[s] else None) for s in self.sensors}
            latest = max((v for v in newest.values() if v is not None), default=None)
            if latest is None or latest < end:
                break
            behind = any(v is None or v < end for v in newest.values())
            if behind and latest < end + self.silence_ns:
                break               # wait for the slower sensors, at most silence_s
            w = self._assemble(end)
            self._next_end = end + self.step_ns
            if w is not None:
                out.append(w)
        return out

    def _assemble(self, end: int) -> Window | None:
        start = end - self.window_ns
        n = int(round(self.window_ns * 1e-9 * self.fs))
        grid = start + np.round(np.arange(n) * (NS / self.fs)).astype(np.int64)
        cols, used, problems = [], [], []
        for s in self.sensors:
            backwards, self._backwards[s] = self._backwards[s], 0
            t = np.fromiter(self._t[s], dtype=np.int64)
            v = np.fromiter(self._v[s], dtype=float)
            keep = (t >= start - 2 * NS / self.fs) & (t <= end + 2 * NS / self.fs)
            t, v = t[keep], v[keep]
            inside = (t >= start) & (t < end)
            if inside.sum() < 2:
                problems.append(f"sensor {s}: silent (no samples in the window)")
                continue
            if not np.all(np.isfinite(v)):
                problems.append(f"sensor {s}: {int(np.count_nonzero(~np.isfinite(v)))} "
                                "sample(s) not finite (NaN or inf)")
                continue
            if np.ptp(v[inside]) == 0:
                problems.append(f"sensor {s}: silent (constant value {v[inside][0]:g})")
                continue
            dt = np.diff(t[inside]) * 1e-9
            rate = 1.0 / float(np.median(dt))
            if abs(rate / self.fs - 1) > 0.02:
                if backwards:
                    problems.append(f"sensor {s}: {backwards} sample(s) out of order (stamp "
                                    "not after the one before) dropped; the rest come at "
                                    f"{rate:.4g} Hz, expected {self.fs:g} Hz")
                else:
                    problems.append(f"sensor {s}: sample rate {rate:.4g} Hz, expected "
                                    f"{self.fs:g} Hz")
                continue
            missing = float(np.sum(dt[dt > 1.5 / self.fs] - 1.0 / self.fs))
            missing += max(0.0, (t[inside][0] - start) * 1e-9 - 1.0 / self.fs)
            missing += max(0.0, (end - t[inside][-1]) * 1e-9 - 1.0 / self.fs)
            if missing > self.max_gap * self.window_ns * 1e-9:
                problems.append(f"sensor {s}: gaps of {missing:.3g} s in the window")
                continue
            cols.append(np.interp(grid, t, v))
            used.append(s)
        if len(used) < self.min_sensors:
            self.skipped.append(f"window ending {end}: {len(used)} usable sensor(s); "
                                + "; ".join(problems))
            return None
        return Window(start, end, np.column_stack(cols), tuple(used), tuple(problems))
