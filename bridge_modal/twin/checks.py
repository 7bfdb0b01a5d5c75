"""Checks of run-file values, once at the boundary: numbers with bounds here; mappings and keys
are the scenario files' own (``io/scenario.py``). Each raises BridgeModalError naming the
field and the value."""

from __future__ import annotations

import math
from typing import Any

from bridge_modal.errors import BridgeModalError
from bridge_modal.io.scenario import as_mapping, check_keys

__all__ = ["as_mapping", "check_keys", "number"]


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
