"""The deck of the twin: Hermite beam elements, reduced to the bare bridge's lowest modes.

The deck is meshed span by span (every support, and both ends of every damage stretch, is a mesh
node) with the Hermite-cubic elements of ``core/fe.py`` (consistent mass). Its bare-bridge modes
below ``modes_up_to_hz`` (shift-invert Lanczos, mass-normalised: Φᵀ M Φ = I, Φᵀ K Φ = Ω²) are the
deck's coordinates in time: q(t) with w(x, t) = Σ_k φ_k(x) q_k(t), φ_k(x) interpolated inside an
element by the same Hermite shape functions that built the matrices. This is how the deck
meets a wheel: through the element shape functions at the wheel's position.

Stiffness changes (temperature, damage) are projected onto the same basis: a damage stretch
contributes ``G = Φᵀ K_stretch Φ``, so the deck's stiffness at time t is
``s(t)·(Ω² − Σ_j d_j(t) G_j)``. The basis is the healthy bridge's (a Ritz basis for the damaged
one): with the default number of modes the lowest damaged frequencies are within 1e-4 of the
damaged FE model's (``test_twin.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from bridge_modal.core.fe import beam_dofs, hermite_element_matrices
from bridge_modal.core.model import Bridge
from bridge_modal.errors import BridgeModalError

#: The most deck DOFs the twin meshes (a clear error instead of a slow run).
MAX_DOFS = 20000


@dataclass(frozen=True)
class DeckModes:
    """The deck's FE mesh and its bare modes (mass-normalised).

    Attributes:
        node_x_m: mesh node positions (m), ascending.
        omega_rad_s: bare modal frequencies (rad/s), ascending, (Nb,).
        phi_w: modal deflections at the nodes (1/√kg), (nodes, Nb); zero at supports.
        phi_t: modal rotations at the nodes (1/(m·√kg)), (nodes, Nb).
        damage_g: per damage stretch, Φᵀ K_stretch Φ (rad²/s²), (zones, Nb, Nb).
        element_length_m: the largest element length (m).
    """

    node_x_m: np.ndarray
    omega_rad_s: np.ndarray
    phi_w: np.ndarray
    phi_t: np.ndarray
    damage_g: np.ndarray
    element_length_m: float

    @property
    def n_modes(self) -> int:
        """Number of retained bare modes."""
        return int(self.omega_rad_s.size)

    @property
    def length_m(self) -> float:
        """Deck length (m)."""
        return float(self.node_x_m[-1])

    def shapes_at(self, x_m: np.ndarray) -> np.ndarray:
        """φ_k(x) of every mode at positions ``x_m`` (m), (len(x), Nb); zero off the deck
        (a wheel there rests on rigid ground)."""
        x = np.atleast_1d(np.asarray(x_m, float))
        nx = self.node_x_m
        e = np.clip(np.searchsorted(nx, x, side="right") - 1, 0, nx.size - 2)
        L = nx[e + 1] - nx[e]
        r = (x - nx[e]) / L
        n1 = 1 - 3 * r ** 2 + 2 * r ** 3
        n2 = L * (r - 2 * r ** 2 + r ** 3)
        n3 = 3 * r ** 2 - 2 * r ** 3
        n4 = L * (r ** 3 - r ** 2)
        out = (n1[:, None] * self.phi_w[e] + n2[:, None] * self.phi_t[e]
               + n3[:, None] * self.phi_w[e + 1] + n4[:, None] * self.phi_t[e + 1])
        out[(x < 0.0) | (x > nx[-1])] = 0.0
        return out


def default_element_length(bridge: Bridge, modes_up_to_hz: float) -> float:
    """A mesh fine enough for the retained modes (m): at least 20 elements per span and 8 per
    half wavelength of a beam mode at ``modes_up_to_hz``."""
    w = 2 * math.pi * modes_up_to_hz
    half_waves = [math.pi / (w * w * m / ei) ** 0.25
                  for ei, m in zip(bridge.flexural_rigidity, bridge.mass_per_length)]
    return min(min(bridge.spans) / 20.0, min(half_waves) / 8.0)


def _mesh(bridge: Bridge, breakpoints: Sequence[float], h: float
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Node positions, support flags and span of each element."""
    supports = np.array(bridge.support_positions_m)
    cuts = np.unique(np.concatenate([supports, np.asarray(breakpoints, float)]))
    xs, span_of = [cuts[:1]], []
    for a, b in zip(cuts[:-1], cuts[1:]):
        n = max(1, int(math.ceil((b - a) / h - 1e-9)))
        pts = a + (b - a) * np.arange(1, n + 1) / n
        pts[-1] = b
        xs.append(pts)
        span = int(np.clip(np.searchsorted(supports, 0.5 * (a + b)) - 1, 0, len(bridge.spans) - 1))
        span_of += [span] * n
    x = np.concatenate(xs)
    is_support = np.isin(x, supports)
    return x, is_support, np.array(span_of)


def build_deck(bridge: Bridge, *, modes_up_to_hz: float, element_length_m: float | None = None,
               damage_stretches_m: Sequence[tuple[float, float]] = (),
               min_modes: int = 6) -> DeckModes:
    """Mesh ``bridge`` and keep its bare modes below ``modes_up_to_hz`` (Hz; at least
    ``min_modes``); ``damage_stretches_m`` are (x0, x1) deck stretches (m) whose stiffness is
    projected for damage."""
    if element_length_m is None:
        # Refine until the mesh resolves the min_modes-th mode too (8 elements a half wave).
        f_min = 0.0
        for ei, m, span in zip(bridge.flexural_rigidity, bridge.mass_per_length, bridge.spans):
            beta = math.pi * (min_modes / len(bridge.spans) + 1) / span
            f_min = max(f_min, beta * beta * math.sqrt(ei / m) / (2 * math.pi))
        h = default_element_length(bridge, max(modes_up_to_hz, f_min))
    else:
        h = element_length_m
    cuts = [v for s in damage_stretches_m for v in s]
    x, support, span_of = _mesh(bridge, cuts, h)
    nn = x.size
    if 2 * nn > MAX_DOFS:
        raise BridgeModalError(f"element_length_m: {h:g} m gives {2 * nn} deck DOFs, more than "
                               f"the {MAX_DOFS} the twin meshes")
    w_dof, t_dof, n = beam_dofs(support)
    Le = np.diff(x)
    ei = np.array(bridge.flexural_rigidity)[span_of]
    mm = np.array(bridge.mass_per_length)[span_of]
    Ke, Me = hermite_element_matrices(Le, ei, mm)
    left = np.arange(nn - 1)
    edofs = np.stack([w_dof[left], t_dof[left], w_dof[left + 1], t_dof[left + 1]], 1)
    r = np.repeat(edofs, 4, axis=1)
    c = np.tile(edofs, (1, 4))
    keep = (r >= 0) & (c >= 0)

    def assemble(values: np.ndarray, elements: np.ndarray | None = None):
        mask = keep if elements is None else keep & elements[:, None]
        return scipy.sparse.coo_matrix((values.reshape(-1, 16)[mask], (r[mask], c[mask])),
                                       (n, n)).tocsc()

    K, M = assemble(Ke), assemble(Me)
    w_max = 2 * math.pi * modes_up_to_hz
    kk = min(n - 2, max(min_modes + 4, 16))
    while True:
        # A fixed start vector: ARPACK's default is random, and the run must be reproducible.
        v0 = np.random.default_rng(0).standard_normal(n)
        vals, vecs = scipy.sparse.linalg.eigsh(K, k=kk, M=M, sigma=0.0, which="LM", v0=v0)
        order = np.argsort(vals)
        vals, vecs = vals[order], vecs[:, order]
        if math.sqrt(max(vals[-1], 0.0)) > w_max or kk >= n - 2:
            break
        kk = min(n - 2, 2 * kk)
    omegas = np.sqrt(np.clip(vals, 0.0, None))
    nb = max(min(min_modes, omegas.size), int(np.count_nonzero(omegas <= w_max)))
    omegas, vecs = omegas[:nb], vecs[:, :nb]
    # Mass-normalise explicitly (ARPACK's are M-orthonormal to its tolerance only).
    vecs = vecs / np.sqrt(np.einsum("ik,ik->k", vecs, M @ vecs))
    vecs *= np.sign(vecs[np.argmax(np.abs(vecs), axis=0), np.arange(nb)])   # a fixed sign
    phi_w = np.zeros((nn, nb))
    phi_w[w_dof >= 0] = vecs[w_dof[w_dof >= 0]]
    phi_t = vecs[t_dof]
    mid = 0.5 * (x[:-1] + x[1:])
    gs = [vecs.T @ (assemble(Ke, (mid > a) & (mid < b)) @ vecs) for a, b in damage_stretches_m]
    g = np.array(gs).reshape(len(gs), nb, nb)
    return DeckModes(node_x_m=x, omega_rad_s=omegas, phi_w=phi_w, phi_t=phi_t, damage_g=g,
                     element_length_m=float(Le.max()))
