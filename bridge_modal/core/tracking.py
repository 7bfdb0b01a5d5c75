"""Which loaded mode is bare bridge mode k: tracking by shape, not by energy threshold.

Heavy vehicles whose own bounce frequency lies near a bridge frequency split that bridge mode
into several coupled modes. On the 25 + 30 + 25 m bridge with six vehicles, the first bridge
mode (4.26 Hz bare) became three modes with bridge energy shares 0.15, 0.44 and 0.43: none is
"bridge-dominated" (share ≥ 0.5), so a list of bridge-dominated frequencies silently drops the
mode and every later mode moves up one place. A deck sensor still sees the bridge mode — as the
coupled mode that carries most of the deck's motion in that shape.

So loaded mode j is scored against bare mode k by the share of j's kinetic energy that lies in
bare mode k's deck shape::

    w[k, j] = bridge_energy_fraction_j · (φ_k·Mφ_j)² / ((φ_k·Mφ_k)(φ_j·Mφ_j))

(M the deck's mass per length, integrated by the trapezoid rule over the sampled shapes), and
bare modes are matched to loaded ones greedily by descending w, each used once. Bare modes that
are themselves a close pair (repeated or nearly so) are scored by the subspace they span, since
a load may rotate the pair.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from bridge_modal.core.model import Bridge
from bridge_modal.core.results import Mode

#: Below this score a bare mode is not considered found among the loaded ones.
MIN_SCORE = 0.2


@dataclass(frozen=True)
class TrackedModes:
    """The loaded counterpart of each bare bridge mode.

    Attributes:
        frequencies_hz: per bare mode k, the frequency (Hz) of its loaded counterpart (NaN
            where none scored at least :data:`MIN_SCORE`).
        scores: per bare mode, the score w of the match (0…1).
        indices: per bare mode, the index of the loaded mode in the list given (−1 if none).
    """

    frequencies_hz: np.ndarray
    scores: np.ndarray
    indices: np.ndarray

    @property
    def complete(self) -> bool:
        """Every bare mode found."""
        return bool(np.all(self.indices >= 0))


def deck_mass_weights(bridge: Bridge, x_m: np.ndarray) -> np.ndarray:
    """Trapezoid weights × mass per length (kg) at the sample points ``x_m`` (m)."""
    x = np.asarray(x_m, dtype=float)
    w = np.zeros_like(x)
    dx = np.diff(x)
    w[:-1] += dx / 2
    w[1:] += dx / 2
    edges = np.cumsum(bridge.spans)
    span = np.minimum(np.searchsorted(edges, x, side="left"), len(bridge.spans) - 1)
    return w * np.asarray(bridge.mass_per_length)[span]


class Tracker:
    """Tracking against one set of bare modes: what depends on them alone (mass weights,
    mass-orthonormal shapes, close pairs) is computed once, for a monitor that matches every
    layout against the same bare bridge."""

    def __init__(self, bridge: Bridge, bare: Sequence[Mode]):
        self.bare = tuple(bare)
        self._nb = len(self.bare)
        if self._nb == 0:
            return
        x = self.bare[0].x_m
        mw = deck_mass_weights(bridge, x)
        B = np.array([m.deflection for m in self.bare])             # (nb, S)
        # Mass-orthonormal bare shapes, weighted for the cosines.
        self._bw = B / np.sqrt(np.einsum("ks,s,ks->k", B, mw, B))[:, None] * mw
        self._mw = mw
        groups = _close_groups(np.array([m.frequency_hz for m in self.bare]))
        self._pairs = [g for g in groups if len(g) > 1]

    def match(self, loaded: Sequence[Mode]) -> TrackedModes:
        """Match each bare mode to the loaded mode that carries most of its shape (see the
        module doc); ``loaded`` sampled at the bare modes' deck points."""
        nb, nl = self._nb, len(loaded)
        if nb == 0 or nl == 0:
            return TrackedModes(np.full(nb, np.nan), np.zeros(nb), np.full(nb, -1))
        L = np.array([m.deflection for m in loaded])           # (nl, S)
        if L.shape[1] != self._bw.shape[1]:
            raise ValueError("bare and loaded modes are sampled at different deck points")
        norm2 = np.einsum("js,s,js->j", L, self._mw, L)
        c2 = (self._bw @ L.T) ** 2 / np.maximum(norm2, 1e-300)[None, :]   # (nb, nl) cos²
        for g in self._pairs:
            # A near-repeated bare pair is scored by its subspace: a load may rotate it.
            c2[g] = c2[g].sum(axis=0)
        share = np.array([m.bridge_energy_fraction for m in loaded])
        w = c2 * share[None, :]
        idx = np.full(nb, -1)
        score = np.zeros(nb)
        used = np.zeros(nl, bool)
        for flat in np.argsort(-w, axis=None):
            k, j = divmod(int(flat), nl)
            if w[k, j] < MIN_SCORE:
                break
            if idx[k] < 0 and not used[j]:
                idx[k], score[k], used[j] = j, w[k, j], True
        freqs = np.array([loaded[j].frequency_hz if j >= 0 else np.nan for j in idx])
        return TrackedModes(freqs, score, idx)


def track(bridge: Bridge, bare: Sequence[Mode], loaded: Sequence[Mode]) -> TrackedModes:
    """Match each bare mode to the loaded mode that carries most of its shape (see module
    doc). Both must be sampled at the same deck points (same ``n_samples``)."""
    return Tracker(bridge, bare).match(loaded)


def _close_groups(f: np.ndarray, rel: float = 1e-3) -> list[list[int]]:
    groups: list[list[int]] = []
    for i, fi in enumerate(f):
        if groups and fi - f[groups[-1][-1]] <= rel * fi:
            groups[-1].append(i)
        else:
            groups.append([i])
    return groups
