"""Model-guided tracking: which identified mode is bare mode k's counterpart.

An OMA tool lists poles; the monitor needs, for each bridge mode it predicts, the one measured
frequency to compare. The model knows more than the frequency: the deck shape of each mode at
the sensor positions. A candidate must lie within ``max_relative`` of the predicted frequency
and have MAC ≥ ``min_mac`` with the predicted shape; among candidates the best is the one with
the highest MAC·(1 − |Δf|/f / max_relative). When two or more candidates pass for one mode —
a heavy vehicle whose own frequency sits near a bridge mode splits it into coupled modes that
all carry its deck shape — the match is flagged ``split``: its frequency is not the bridge's
alone and is not evidence of a change (the monitor reports it, and does not grade it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from bridge_modal.oma.shapes import mac


@dataclass(frozen=True)
class Match:
    """The identified counterpart of one predicted mode.

    Attributes:
        index: position in the identified list (−1: none).
        frequency_hz: its frequency (NaN: none).
        mac: MAC between its shape and the predicted one (0: none).
        split: more than one identified mode passed (a traffic-split bridge mode).
    """

    index: int
    frequency_hz: float
    mac: float
    split: bool


def match_modes(identified: Sequence, predicted_hz: Sequence[float], predicted_shapes: np.ndarray,
                *, max_relative: float = 0.05, min_mac: float = 0.8) -> list[Match]:
    """One :class:`Match` per predicted mode. ``identified``: modes with ``frequency_hz`` and
    ``shape`` (at the same sensors, same order); ``predicted_shapes``: (sensors, modes)."""
    out = []
    used: set[int] = set()
    shapes = np.asarray(predicted_shapes, float)
    for k, fk in enumerate(predicted_hz):
        cands = []
        for j, m in enumerate(identified):
            rel = abs(m.frequency_hz / fk - 1.0)
            if rel > max_relative or j in used:
                continue
            c = mac(np.asarray(m.shape, float), shapes[:, k])
            if c >= min_mac:
                cands.append((c * (1.0 - rel / max_relative), j, c))
        if not cands:
            out.append(Match(-1, float("nan"), 0.0, False))
            continue
        cands.sort(reverse=True)
        _, j, c = cands[0]
        used.add(j)
        out.append(Match(j, float(identified[j].frequency_hz), float(c), len(cands) > 1))
    return out
