"""The solver-facing side of the monitor: a layout in, the loaded counterparts of the
lowest bare bridge modes out (tracked by deck shape, warm-started)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from bridge_modal.core.model import Bridge, Scenario
from bridge_modal.core.results import ModalResult, deflections_at
from bridge_modal.core.tracking import Tracker
from bridge_modal.errors import BridgeModalError
from bridge_modal.solver import solve


@dataclass(frozen=True)
class Prediction:
    """The loaded bridge now.

    Attributes:
        stamp_ns: time of the layout (integer ns, from the message header: kept exact, since
            float seconds are ~0.1 µs coarse at today's epoch).
        predicted_hz: loaded counterparts of the lowest bare bridge modes, ascending (Hz).
        bare_hz: the same modes of the bare bridge (Hz).
        result: the full modal result.
        solve_time_s: how long the solve took (s).
    """

    stamp_ns: int
    predicted_hz: tuple[float, ...]
    bare_hz: tuple[float, ...]
    result: ModalResult
    solve_time_s: float

    @property
    def stamp_s(self) -> float:
        """The layout's time in seconds (for window arithmetic; :attr:`stamp_ns` is exact)."""
        return self.stamp_ns * 1e-9


class Predictor:
    """Solves layouts for the loaded counterparts of the lowest ``modes`` bare bridge modes,
    warm-started.

    Each bare mode's loaded counterpart is the loaded mode carrying most of its deck shape
    (:func:`bridge_modal.core.tracking.track`), so a bridge mode that a heavy vehicle splits
    into several coupled modes is still found, and later modes do not move up a place.
    Traffic moves a bridge frequency by a few per cent, so the roots are sought in windows of
    ±``window`` around the bare values, each window proved complete by the count. If a bare
    mode has no counterpart there, one window over the whole band (0.6 × the first to 1.3 × the
    last bare frequency) is solved, and only if that fails too the full spectrum.
    Frequencies are returned ascending."""

    #: Deck points at which shapes are sampled for tracking (enough for the lowest ~10 modes
    #: of a few spans; the score is a ratio of integrals of smooth shapes).
    SAMPLES = 41

    def __init__(self, bridge: Bridge, modes: int, window: float = 0.1):
        self.bridge = bridge
        self.modes = modes
        bare = solve(Scenario(bridge), modes=modes, n_samples=self.SAMPLES)
        self._bare_modes = bare.modes
        self._bare_result = bare
        self._tracker = Tracker(bridge, bare.modes)
        self.bare_hz = tuple(float(f) for f in bare.frequencies_hz)
        # Windows around the bare frequencies, merged where they overlap.
        wins: list[list[float]] = []
        for f in self.bare_hz:
            lo, hi = f * (1 - window), f * (1 + window)
            if wins and lo <= wins[-1][1]:
                wins[-1][1] = hi
            else:
                wins.append([lo, hi])
        self.windows_hz = [(lo, hi) for lo, hi in wins]
        self._last: ModalResult | None = None

    def bare_shapes_at(self, x_m: Sequence[float]) -> np.ndarray:
        """The bare modes' deck shapes at positions ``x_m`` (m), (positions, modes): what a
        loaded counterpart carries by construction (it is tracked by this shape)."""
        return deflections_at(self._bare_modes, x_m)

    def _answer(self, result: ModalResult) -> tuple[float, ...] | None:
        t = self._tracker.match(result.modes)
        if not (result.count_verified and t.complete):
            return None
        self._last = result
        return tuple(sorted(float(f) for f in t.frequencies_hz))

    def predict(self, scenario: Scenario) -> tuple[tuple[float, ...], ModalResult]:
        """(predicted frequencies in Hz, ascending, one per bare mode; result) for
        ``scenario``. Raises BridgeModalError if a bare mode has no loaded counterpart even
        in the full spectrum."""
        # An empty deck (nobody, or everybody off it) is the bare bridge: its frequencies are
        # the bare solve's, so that the traffic shift is 0 exactly, not the 1e-14 by which two
        # solves' roots differ.
        if not scenario.vehicles:
            return self.bare_hz, self._bare_result
        result = solve(scenario, windows_hz=self.windows_hz, warm_start=self._last,
                       n_samples=self.SAMPLES)
        if not result.vehicles_on_deck:
            return self.bare_hz, result
        answer = self._answer(result)
        if answer is None:
            # One window over the whole band: it still skips the clusters of vehicle modes far
            # below the first bridge mode, which are most of the cost of a full solve.
            lo, hi = self.bare_hz[0] * 0.6, self.bare_hz[-1] * 1.3
            result = solve(scenario, windows_hz=[(lo, hi)], n_samples=self.SAMPLES)
            answer = self._answer(result)
        if answer is None:
            result = solve(scenario, max_frequency_hz=self.bare_hz[-1] * 2.0,
                           n_samples=self.SAMPLES)
            answer = self._answer(result)
        if answer is None:
            raise BridgeModalError(
                "no loaded counterpart of every bare bridge mode up to "
                f"{self.bare_hz[-1] * 2.0:.4g} Hz (count verified: {result.count_verified})")
        return answer, result
