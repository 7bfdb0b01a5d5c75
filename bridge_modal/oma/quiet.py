"""Traffic-aware identification: the windows' samples when no vehicle is on the deck.

Under flowing traffic the loaded system changes from second to second, and heavy vehicles'
own modes straddle the bridge's: a whole window identifies a blur of systems (mode 1 found in
2 of 7 ten-minute windows, biased by −4.5 %, in the study of ``bench/traffic_aware_study.py``).
But between vehicles the deck is empty, and then it *is* the bare bridge, ringing from the
ambient load and in free decay after the last vehicle left. The monitor knows, from the
traffic positions, exactly when that is; these helpers pick those samples, and
``oma.identify(…, use=mask)`` identifies from them at their true times (correlations from
pairs of used samples at their true lag, ``ssi.correlations``; runs are never joined end to
end). Pure numpy.
"""

from __future__ import annotations

import numpy as np

#: An empty stretch shorter than this (s) is not used: the deck's response right after a
#: vehicle leaves is still settling on the supports' scale, and short pieces add joins.
MIN_RUN_S = 2.0


def quiet_samples(occupied: np.ndarray, sample_rate_hz: float,
                  min_run_s: float = MIN_RUN_S) -> np.ndarray:
    """The samples of runs of at least ``min_run_s`` seconds with the deck empty
    (``occupied``: per sample, whether a vehicle is on the deck), as a boolean mask."""
    occ = np.asarray(occupied, bool)
    keep = np.zeros(occ.size, bool)
    if occ.size == 0:
        return keep
    free = ~occ
    edges = np.diff(np.concatenate([[0], free.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    need = max(1, int(round(min_run_s * sample_rate_hz)))
    for a, b in zip(starts, ends):
        if b - a >= need:
            keep[a:b] = True
    return keep


def runs(mask: np.ndarray) -> int:
    """How many separate runs of True ``mask`` holds."""
    m = np.asarray(mask, bool)
    return int(np.sum(m & ~np.concatenate([[False], m[:-1]]))) if m.size else 0
