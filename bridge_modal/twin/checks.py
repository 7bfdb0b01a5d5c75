"""Checks of run-file values, once at the boundary: numbers with bounds here; mappings and keys
are the scenario files' own (``io/scenario.py``). Each raises BridgeModalError naming the
field and the value."""

from __future__ import annotations

import math
from typing import Any

from bridge_modal.errors import BridgeModalError
from bridge_modal.io.scenario import as_mapping, check_keys

__all__ = ["as_mapping", "check_keys", "number"]


#: What a twin run may ask for: beyond these it would run for days or exhaust memory, or is
#: not a road bridge (a refusal names the bound).
MAX_DURATION_S = 7 * 86400.0
MAX_SAMPLE_RATE_HZ = 10_000.0
#: Sensor samples of one run (duration × rate × sensors): 8 bytes each, 1.6 GB at the bound.
MAX_SAMPLES = 2e8
MAX_SPEED_M_S = 100.0
MAX_VEHICLES_PER_MINUTE = 600.0
#: Vehicles one run's random traffic may draw (rate × duration).
MAX_RUN_VEHICLES = 200_000
#: |EI change| per °C, and per °C of frost (real decks: −0.1…−0.3 %/°C, frost ~1 %/°C).
MAX_ALPHA_PER_C = 0.05


def number(where: str, value: Any, *, low: float | None = None, high: float | None = None,
           low_open: bool = False) -> float:
    """``value`` as a finite float within [low, high] ((low, high] with ``low_open``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise BridgeModalError(f"{where}: expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise BridgeModalError(f"{where}: must be finite, got {value!r}")
    if low is not None and (x < low or (low_open and x == low)):
        raise BridgeModalError(f"{where}: must be {'>' if low_open else '>='} {low:g}, "
                               f"got {value!r}")
    if high is not None and x > high:
        raise BridgeModalError(f"{where}: must be <= {high:g}, got {value!r}")
    return x
