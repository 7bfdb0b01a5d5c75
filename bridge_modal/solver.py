"""The solver front door: argument checks, method choice, warm starts across layouts."""

from __future__ import annotations

import math
import numbers
from typing import Sequence

import numpy as np

from bridge_modal.core.exact import solve_exact
from bridge_modal.core.fe import solve_fe
from bridge_modal.core.model import Scenario
from bridge_modal.core.results import ModalResult
from bridge_modal.core.spectrum import MAX_ROOTS as MAX_MODES
from bridge_modal.errors import BridgeModalError

METHODS = ("exact", "fe")
DEFAULT_MODES = 10


def _check_request(modes: object, max_frequency_hz: object, method: object
                   ) -> tuple[int | None, float | None]:
    if method not in METHODS:
        raise BridgeModalError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if modes is not None and max_frequency_hz is not None:
        raise BridgeModalError("modes and max_frequency_hz: give one of them, not both")
    if modes is None and max_frequency_hz is None:
        modes = DEFAULT_MODES
    if modes is not None:
        if isinstance(modes, bool) or not isinstance(modes, numbers.Integral) or int(modes) < 1:
            raise BridgeModalError(f"modes: expected a positive integer, got {modes!r}")
        if int(modes) > MAX_MODES:
            raise BridgeModalError(f"modes: at most {MAX_MODES} in one solve, got {modes}")
        return int(modes), None
    try:
        f = float(max_frequency_hz)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise BridgeModalError(
            f"max_frequency_hz: expected a positive number, got {max_frequency_hz!r}") from None
    if not (math.isfinite(f) and f > 0):
        raise BridgeModalError(f"max_frequency_hz: expected a positive number, got {max_frequency_hz!r}")
    return None, f


def solve(scenario: Scenario, modes: int | None = None, *, max_frequency_hz: float | None = None,
          method: str = "exact", warm_start: ModalResult | Sequence[float] | None = None,
          n_samples: int = 201, max_element_length_m: float | None = None,
          windows_hz: Sequence[tuple[float, float]] | None = None) -> ModalResult:
    """Natural frequencies and modes of the loaded bridge, ascending.

    Args:
        scenario: bridge and vehicles (``load_scenario`` or built from the model classes).
        modes: how many of the lowest modes (default 10 when ``max_frequency_hz`` is not given).
        max_frequency_hz: or every mode below this frequency (Hz).
        method: "exact" (dynamic stiffness with eigenvalue counting) or "fe" (Hermite FE).
        warm_start: a previous result (or its ω in rad/s) for a nearby layout; exact only.
        n_samples: deck points at which mode shapes are sampled.
        max_element_length_m: FE mesh size (m); FE only.
        windows_hz: instead of ``modes``/``max_frequency_hz``: every mode inside these
            disjoint frequency intervals (Hz), each proved complete by the count; exact only.
    """
    if not isinstance(scenario, Scenario):
        raise BridgeModalError(f"scenario: expected a Scenario, got {type(scenario).__name__}")
    if windows_hz is not None:
        if modes is not None or max_frequency_hz is not None or method != "exact":
            raise BridgeModalError("windows_hz: only with method='exact' and without modes "
                                   "or max_frequency_hz")
        wins = [(float(a), float(b)) for a, b in windows_hz]
        if any(not (0 < a < b < math.inf) for a, b in wins):
            raise BridgeModalError(f"windows_hz: expected intervals 0 < lo < hi, got {wins}")
        n_modes, fmax = None, None
    else:
        n_modes, fmax = _check_request(modes, max_frequency_hz, method)
    if method == "fe":
        return solve_fe(scenario, modes=n_modes, max_frequency_hz=fmax,
                        max_element_length_m=max_element_length_m, n_samples=n_samples)
    guesses: Sequence[float] | np.ndarray | None = None
    if isinstance(warm_start, ModalResult):
        guesses = warm_start.omegas_rad_s if warm_start.method == "exact" else None
    elif warm_start is not None:
        guesses = list(warm_start)
    return solve_exact(scenario, modes=n_modes, max_frequency_hz=fmax, warm_start=guesses,
                       n_samples=n_samples,
                       windows_hz=None if windows_hz is None else wins)


class ModalSolver:
    """Solves a stream of layouts of one bridge, each warm-started from the last result.

    The core never reads a clock: callers pass layouts in the order they happened.
    """

    def __init__(self, modes: int | None = None, *, max_frequency_hz: float | None = None,
                 n_samples: int = 201):
        self.modes, self.max_frequency_hz = _check_request(modes, max_frequency_hz, "exact")
        self.n_samples = n_samples
        self.last: ModalResult | None = None

    def solve(self, scenario: Scenario) -> ModalResult:
        """Solve ``scenario``, reusing the previous roots as starting points."""
        result = solve(scenario, self.modes, max_frequency_hz=self.max_frequency_hz,
                       warm_start=self.last, n_samples=self.n_samples)
        self.last = result
        return result
