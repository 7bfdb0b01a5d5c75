"""Indices that compare the loaded bridge with the bare one.

VIINF, the paper's vehicle influence index on natural frequency (Eq. 61)::

    VIINF = (ω_v¹ − ω_0¹) / ω_0¹ × 100 %

with ω_0¹ the bare bridge's first natural frequency and ω_v¹ the loaded bridge's first one. The
loaded system's lowest roots are often the vehicles' own bounce and pitch modes; the paper's
ω_v¹ is the bridge's, so here it is the first *bridge-dominated* mode (energy fraction ≥ 0.5).
The same ratio for the i-th bridge mode is the traffic shift reported per mode by the node.
"""

from __future__ import annotations

import math

from bridge_modal.errors import BridgeModalError


def viinf_percent(loaded_omega: float, bare_omega: float) -> float:
    """VIINF (Eq. 61) in %: the relative change of a bridge frequency caused by the vehicles.

    Args:
        loaded_omega: the loaded bridge's frequency (any unit, same as ``bare_omega``).
        bare_omega: the bare bridge's frequency (> 0).
    """
    if not (math.isfinite(bare_omega) and bare_omega > 0):
        raise BridgeModalError(f"bare_omega: must be a positive number, got {bare_omega!r}")
    return (loaded_omega - bare_omega) / bare_omega * 100.0


def traffic_compensated(measured: float, bare: float, predicted: float) -> float:
    """A measured frequency with the predicted traffic effect removed: measured × bare ÷
    predicted (same unit as the inputs). On a healthy bridge it stays at the bare value."""
    if not (math.isfinite(predicted) and predicted > 0):
        raise BridgeModalError(f"predicted: must be a positive number, got {predicted!r}")
    return measured * bare / predicted
