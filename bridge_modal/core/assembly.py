"""Assembly of the coupled system's dynamic stiffness K(ω) in banded storage (the role of the
paper's numerical assembly, Sect. 4, Eq. 56).

Unknowns are ordered along the deck: at each node its deflection w (absent at supports) and
slope θ, and right after the node under a vehicle's first wheel on the deck, that vehicle's four
DOFs. Every coupling then stays within a few places of the diagonal, so K(ω) is banded; its
half-bandwidth grows only where vehicles overlap (two lanes, a support between wheels).

The index work is done once per layout (:class:`DynamicStiffness`); evaluating K at a batch of
frequencies is then a few vectorised numpy operations and one ``np.bincount`` scatter, because
Python loops over sections would cost more than the factorisation itself.

Slopes are carried as ``θ·ℓ`` (ℓ the node's shorter neighbouring section) and body pitch as
``θ·a``: a symmetric diagonal scaling (a congruence) that changes neither the inertia nor the
roots, but brings all pivots to one order of magnitude so that the LU factorisation rarely needs
to exchange rows (see ``counting.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bridge_modal.core.layout import Layout
from bridge_modal.core.section import (clamped_count, frequency_parameter,
                                       section_stiffness_matrices, stiffness_functions)
from bridge_modal.core.vehicle import vehicle_matrices


@dataclass(frozen=True)
class DofMap:
    """Global numbering of the unknowns (−1: held at zero)."""

    node_w: np.ndarray
    node_theta: np.ndarray
    vehicle: np.ndarray        # (n_vehicles, 4): Y_t1, Y_t2, Y_b, θ
    scale: np.ndarray          # physical value = scale · stored value
    n: int


def number_dofs(layout: Layout) -> DofMap:
    """Number the unknowns of the exact model along the deck."""
    nn = layout.n_nodes
    anchor = np.where(layout.wheel_node[:, 0] >= 0, layout.wheel_node[:, 0],
                      layout.wheel_node[:, 1]) if len(layout.vehicles) else np.zeros(0, int)
    by_node: dict[int, list[int]] = {}
    for iv, node in enumerate(anchor):
        by_node.setdefault(int(node), []).append(iv)
    L = layout.section_length_m
    ell = np.empty(nn)
    ell[0], ell[-1] = L[0], L[-1]
    if nn > 2:
        ell[1:-1] = np.minimum(L[:-1], L[1:])
    # Powers of two, so that scaling an entry is exact: a rounded scale would break the exact
    # rigid-body null space of a very short section, whose entries are huge.
    ell = np.exp2(np.round(np.log2(ell)))
    node_w = np.full(nn, -1, dtype=np.int64)
    node_theta = np.empty(nn, dtype=np.int64)
    vehicle = np.empty((len(layout.vehicles), 4), dtype=np.int64)
    scale: list[float] = []
    k = 0
    for i in range(nn):
        if not layout.node_is_support[i]:
            node_w[i] = k
            scale.append(1.0)
            k += 1
        node_theta[i] = k
        scale.append(1.0 / ell[i])
        k += 1
        for iv in by_node.get(i, ()):
            vehicle[iv] = np.arange(k, k + 4)
            scale.extend([1.0, 1.0, 1.0, 1.0 / layout.vehicles[iv].wheelbase])
            k += 4
    return DofMap(node_w, node_theta, vehicle, np.array(scale), k)


class DynamicStiffness:
    """K(ω) of one layout, evaluated in LAPACK general-band storage for batches of ω.

    Attributes:
        layout, dofs: what was assembled.
        half_bandwidth: kl = ku of the band.
    """

    def __init__(self, layout: Layout):
        self.layout = layout
        self.dofs = dofs = number_dofs(layout)
        n = dofs.n
        nodes = np.arange(layout.n_nodes)
        left, right = nodes[:-1], nodes[1:]
        # Section DOFs (w1, θ1, w2, θ2).
        sec = np.stack([dofs.node_w[left], dofs.node_theta[left],
                        dofs.node_w[right], dofs.node_theta[right]], axis=1)
        rows_s = np.repeat(sec, 4, axis=1)              # (ns, 16) row dof of entry (r, c)
        cols_s = np.tile(sec, (1, 4))
        # Vehicles (w1, w2, Y_t1, Y_t2, Y_b, θ): static K and mass M.
        nv = len(layout.vehicles)
        if nv:
            # 6×6 vehicle matrices on (w1, w2, Y_t1, Y_t2, Y_b, θ) spread onto (w, θ) of the
            # wheel nodes through the rigid arm w_tyre = w + e·θ (layout.py).
            wn = layout.wheel_node
            nodes = np.clip(wn, 0, None)
            KM = [vehicle_matrices(v) for v in layout.vehicles]
            kv6 = np.stack([k for k, _ in KM])
            mv6 = np.stack([m for _, m in KM])
            # Expansion map: 8 columns (w1, θ1, w2, θ2, 4 vehicle DOFs) → the 6 local DOFs.
            G = np.zeros((nv, 6, 8))
            G[:, 0, 0] = 1.0
            G[:, 0, 1] = layout.wheel_offset_m[:, 0]
            G[:, 1, 2] = 1.0
            G[:, 1, 3] = layout.wheel_offset_m[:, 1]
            G[:, 2:, 4:] = np.eye(4)
            kv8 = np.einsum("vai,vab,vbj->vij", G, kv6, G)
            mv8 = np.einsum("vai,vab,vbj->vij", G, mv6, G)
            w_d = np.where(wn >= 0, dofs.node_w[nodes], -1)
            t_d = np.where((wn >= 0) & (layout.wheel_offset_m != 0), dofs.node_theta[nodes], -1)
            vdofs = np.concatenate([np.stack([w_d[:, 0], t_d[:, 0], w_d[:, 1], t_d[:, 1]], 1),
                                    dofs.vehicle], axis=1)                  # (nv, 8)
            kv = kv8.reshape(nv, 64)
            mv = mv8.reshape(nv, 64)
        else:
            vdofs = np.zeros((0, 8), dtype=np.int64)
            kv = mv = np.zeros((0, 64))
        rows_v = np.repeat(vdofs, 8, axis=1)
        cols_v = np.tile(vdofs, (1, 8))
        valid_s = (rows_s >= 0) & (cols_s >= 0)
        valid_v = (rows_v >= 0) & (cols_v >= 0) & ((kv != 0) | (mv != 0))
        all_r = np.concatenate([rows_s[valid_s], rows_v[valid_v]])
        all_c = np.concatenate([cols_s[valid_s], cols_v[valid_v]])
        b = int(np.max(np.abs(all_r - all_c))) if all_r.size else 0
        self.half_bandwidth = b = max(b, 1)
        self.ldab = ldab = 3 * b + 1
        self.n = n
        # Storage: batch array of shape (batch, n, ldab) so that [k].T is LAPACK's (ldab, n)
        # Fortran-ordered band with A[i, j] at [2b + i - j, j].
        def flat(r: np.ndarray, c: np.ndarray) -> np.ndarray:
            return c * ldab + (2 * b + r - c)

        sc = dofs.scale
        self._valid_s = valid_s
        self._flat_s = flat(rows_s[valid_s], cols_s[valid_s])
        self._scale_s = (sc[np.clip(rows_s, 0, None)] * sc[np.clip(cols_s, 0, None)])[valid_s]
        self._flat_v = flat(rows_v[valid_v], cols_v[valid_v])
        scale_v = (sc[np.clip(rows_v, 0, None)] * sc[np.clip(cols_v, 0, None)])[valid_v]
        self._kv = kv[valid_v] * scale_v
        self._mv = mv[valid_v] * scale_v
        self._L = layout.section_length_m
        self._EI = layout.section_flexural_rigidity
        self._m = layout.section_mass_per_length

    def evaluate(self, omegas: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                    np.ndarray]:
        """K at each ω (rad/s) of a batch.

        Returns:
            ``(bands, j0, log_abs_delta, sign_delta)``: ``bands`` of shape (batch, n, ldab)
            (``bands[k].T`` is LAPACK band storage with kl = ku = half_bandwidth); ``j0`` the
            number of section clamped–clamped frequencies below each ω; and the log-magnitude
            and sign of ``Π Δ/cosh λ`` over sections, which turns det K into a function without
            poles.
        """
        w = np.atleast_1d(np.asarray(omegas, dtype=float))
        nb = w.size
        lam = frequency_parameter(w[:, None], self._L, self._EI, self._m)
        F, dsc = stiffness_functions(lam)
        Ks = section_stiffness_matrices(F, self._L, self._EI).reshape(nb, -1, 16)
        vals_s = Ks[:, self._valid_s] * self._scale_s
        vals_v = self._kv[None, :] - (w ** 2)[:, None] * self._mv[None, :]
        size = self.n * self.ldab
        offsets = (np.arange(nb) * size)[:, None]
        idx = np.concatenate([(self._flat_s[None, :] + offsets).ravel(),
                              (self._flat_v[None, :] + offsets).ravel()])
        vals = np.concatenate([vals_s.ravel(), vals_v.ravel()])
        bands = np.bincount(idx, weights=vals, minlength=nb * size).reshape(nb, self.n, self.ldab)
        j0 = clamped_count(lam, dsc).sum(axis=1)
        with np.errstate(divide="ignore"):
            log_abs_delta = np.log(np.abs(dsc)).sum(axis=1)
        sign_delta = np.prod(np.sign(dsc), axis=1)
        return bands, j0, log_abs_delta, sign_delta

    def dense(self, omega: float) -> np.ndarray:
        """K(ω) as a dense symmetric matrix in the stored (scaled) unknowns; for tests and for
        small problems."""
        band = self.evaluate(np.array([omega]))[0][0].T
        b = self.half_bandwidth
        A = np.zeros((self.n, self.n))
        for j in range(self.n):
            lo, hi = max(0, j - b), min(self.n, j + b + 1)
            A[lo:hi, j] = band[2 * b + np.arange(lo, hi) - j, j]
        return A
