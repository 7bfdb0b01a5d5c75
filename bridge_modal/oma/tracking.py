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
        std_hz: the identified frequency's standard deviation (Hz; NaN: none given).
    """

    index: int
    frequency_hz: float
    mac: float
    split: bool
    std_hz: float = float("nan")


def match_modes(identified: Sequence, predicted_hz: Sequence[float], predicted_shapes: np.ndarray,
                *, max_relative: float = 0.05, min_mac: float = 0.8) -> list[Match]:
    """One :class:`Match` per predicted mode. ``identified``: modes with ``frequency_hz`` and
    ``shape`` (at the same sensors, same order) and optionally ``frequency_std_hz``;
    ``predicted_shapes``: (sensors, modes)."""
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
        out.append(Match(j, float(identified[j].frequency_hz), float(c), len(cands) > 1,
                         float(getattr(identified[j], "frequency_std_hz", float("nan")))))
    return out


# --- tracking across windows ---------------------------------------------------------------
# Continuous monitoring stores each window's identified modes in unsorted "slots": slot K is
# not the same physical mode from one window to the next. A physical mode shows as a dense
# cluster of frequencies across windows; tracking assigns each window's slots to clusters.

def reference_frequencies(slots_hz: np.ndarray, mpc: np.ndarray | None = None, *,
                          min_mpc: float = 0.0, min_share: float = 0.25,
                          bandwidth: float = 0.01, separation: float = 0.03) -> list[float]:
    """The physical modes in a table of untracked windows: the peaks of the density of all
    identified frequencies (Gaussian kernel of relative width ``bandwidth`` on log f) that
    are found in at least ``min_share`` of the windows (within ``separation / 2``) and lie at least
    ``separation`` apart (relative). Each is refined to the median of the frequencies within
    ``separation / 2``. Hz, ascending."""
    S = np.asarray(slots_hz, float)
    ok = np.isfinite(S) & (S > 0)
    if mpc is not None:
        ok &= np.nan_to_num(np.asarray(mpc, float)) >= min_mpc
    f = np.log(S[ok])
    if f.size == 0:
        return []
    grid = np.arange(f.min() - 3 * bandwidth, f.max() + 3 * bandwidth, bandwidth / 4)
    dens = np.zeros_like(grid)
    for chunk in np.array_split(f, max(1, f.size // 2000)):
        dens += np.exp(-0.5 * ((grid[:, None] - chunk[None, :]) / bandwidth) ** 2).sum(axis=1)
    peaks = [i for i in range(1, grid.size - 1) if dens[i] >= dens[i - 1] and
             dens[i] > dens[i + 1]]
    peaks.sort(key=lambda i: -dens[i])
    chosen: list[float] = []
    n = S.shape[0]
    logS = np.where(ok, np.log(np.where(ok, S, 1.0)), np.nan)
    for i in peaks:
        g = grid[i]
        if any(abs(g - c) < separation for c in chosen):
            continue
        near = np.abs(logS - g) <= separation / 2
        if np.any(near, axis=1).sum() < min_share * n:
            continue
        chosen.append(g)
    out = []
    for g in sorted(chosen):
        near = np.abs(logS - g) <= separation / 2
        out.append(float(np.exp(np.median(logS[near]))) if near.any() else float(np.exp(g)))
    return out


def track_slots(slots_hz: np.ndarray, references_hz: Sequence[float],
                mpc: np.ndarray | None = None, *, min_mpc: float = 0.0,
                max_relative: float = 0.03) -> np.ndarray:
    """Per window, the frequency of each reference mode (Hz; NaN when none): the slot nearest
    the reference within ``max_relative`` (with MPC ≥ ``min_mpc`` when given), each slot used
    once, the closest pairs first. (windows, references)."""
    S = np.asarray(slots_hz, float)
    refs = np.asarray(references_hz, float)
    ok = np.isfinite(S) & (S > 0)
    if mpc is not None:
        ok &= np.nan_to_num(np.asarray(mpc, float)) >= min_mpc
    out = np.full((S.shape[0], refs.size), np.nan)
    for i in range(S.shape[0]):
        pairs = []
        for j in np.flatnonzero(ok[i]):
            rel = np.abs(S[i, j] / refs - 1.0)
            for k in np.flatnonzero(rel <= max_relative):
                pairs.append((rel[k], j, k))
        used_s, used_r = set(), set()
        for _, j, k in sorted(pairs):
            if j in used_s or k in used_r:
                continue
            used_s.add(j)
            used_r.add(k)
            out[i, k] = S[i, j]
    return out
