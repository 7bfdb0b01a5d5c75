"""Eigenvalue counting (Wittrick–Williams) and the characteristic function F(ω).

Wittrick & Williams (QJMAM 24, 1971): for a structure assembled from exact member stiffnesses,
the number of natural frequencies strictly below a trial ω is::

    J(ω) = J0(ω) + s{K(ω)}

where ``s{K}`` is the number of negative eigenvalues of the assembled dynamic stiffness and
``J0`` the number of frequencies below ω of the members with all their ends clamped. Here the
members are the beam sections (``section.clamped_count``) and the vehicles: each vehicle's four
DOFs are condensed onto the deck deflections under its wheels, ``K_eff = K_cc − K_cv A⁻¹ K_vc``
with ``A = K_vv − ω² M_vv``, so it contributes as many frequencies as it has on rigid ground
below ω (Sylvester: inertia(K) = inertia(A) + inertia(K_eff)). ``A⁻¹`` comes in closed form from
the vehicle's rigid-ground modes, precomputed once.

What remains is a symmetric matrix over the deck's (w, θ) unknowns that is block tridiagonal
when the nodes are grouped so that every section and every vehicle joins a group to itself or to
its neighbour. Its inertia and log-determinant come from block cyclic reduction: eliminating the
odd groups at once is a congruence, so the negative pivots of the eliminated blocks add up to
``s{K}``; the even groups form a half-size block-tridiagonal Schur complement; repeat. That is
O(log groups) vectorised numpy steps for a whole batch of trial frequencies, instead of a Python
loop along the deck, and it needs no pivoting across blocks (the assembled matrix is symmetric
and the blocks are the physical substructures Wittrick–Williams counts with).

``F(ω) = det K_eff · Π_sections Δ/cosh λ · Π_vehicles Π_k (ω_k² − ω²)`` has no poles; its zeros
are exactly the natural frequencies, and it changes sign across every simple one. Roots are
polished on F; J proves that none is missed.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from bridge_modal.core import native
from bridge_modal.core.layout import Layout
from bridge_modal.core.section import (_SERIES, _SHORT_SERIES, clamped_count,
                                       frequency_parameter, short_section_matrices,
                                       stiffness_derivatives, stiffness_functions)
from bridge_modal.core.vehicle import rigid_ground_modes
from bridge_modal.errors import BridgeModalError


@dataclass(frozen=True)
class Evaluation:
    """Count and characteristic function at a batch of trial frequencies.

    Attributes:
        omega_rad_s: the trial frequencies (rad/s).
        count: J(ω), natural frequencies strictly below each ω.
        log_abs_f: ln|F(ω)|.
        sign_f: sign of F(ω), ±1 (0 where a pivot vanished exactly).
    """

    omega_rad_s: np.ndarray
    count: np.ndarray
    log_abs_f: np.ndarray
    sign_f: np.ndarray


@dataclass(frozen=True)
class Isolated:
    """Roots found inside count-proved brackets (``CountingSystem.isolate_roots``).

    Attributes:
        omegas: each distinct root (rad/s), ascending.
        multiplicity: its multiplicity.
        top_rad_s, count_at_top: the upper end of the bracket each root was isolated in, and
            J there.
        evaluations: trial frequencies evaluated.
        fallbacks: roots finished by bisection on the count alone (F too noisy for the
            secant, or a bracket narrowed to round-off).
        non_monotone: the count decreased somewhere (a numerical failure of the count).
        beyond_capacity: roots found but not returned (should be 0).
        at_zero: roots reported at ω = 0: the count holds a mode with ω² ≤ 0 (a vehicle
            whose stiffness matrix is singular to round-off).
    """

    omegas: np.ndarray
    multiplicity: np.ndarray
    top_rad_s: np.ndarray
    count_at_top: np.ndarray
    evaluations: int
    fallbacks: int
    non_monotone: bool
    beyond_capacity: int
    at_zero: int


def _small_ldl_inverse(D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Jordan elimination without pivoting of a stack of small symmetric blocks.

    Returns ``(inverse, pivots)``; the pivots (last axis) are those of each block's
    ``L D Lᵀ``, so their signs are the block's inertia. Runs under the caller's errstate.
    """
    A = D.copy()
    s = A.shape[-1]
    inv = np.zeros_like(A)
    diag = np.arange(s)
    inv[..., diag, diag] = 1.0
    pivots = np.empty(A.shape[:-1])
    for k in range(s):
        p = A[..., k, k].copy()
        pivots[..., k] = p
        rinv = (1.0 / p)[..., None]
        row = A[..., k, :] * rinv
        irow = inv[..., k, :] * rinv
        col = A[..., :, k, None].copy()
        col[..., k, :] = 0.0
        A -= col * row[..., None, :]
        inv -= col * irow[..., None, :]
        A[..., k, :] = row
        inv[..., k, :] = irow
    return inv, pivots


#: A section shorter than this fraction of its span is carried in rigid-link unknowns.
SHORT_SECTION = 0.005
#: At most this many consecutive sections are carried in one tree of rigid-link unknowns.
MAX_SHORT_RUN = 16
#: The kernel keeps a vehicle mode as an explicit unknown instead of condensing it when the
#: trial ω² is within this fraction of the mode's ω_k² (its condensed stiffness would be
#: ~1/fraction times the tyre stiffness, and the elimination would lose that many digits).
POLE_NEAR = 1e-2


def _bound_short_runs(short: np.ndarray, length_m: np.ndarray) -> None:
    """Cut runs of consecutive short sections to at most MAX_SHORT_RUN, in place.

    A child's physical w and θ are its ancestors' unknowns carried rigidly plus its own, so a
    run of r short sections gives term lists of length ~r and ~r² entries per section: dense
    traffic (wheels every few centimetres, each section under SHORT_SECTION of its span) makes the whole
    deck one run and the index maps alone run out of memory. Each overlong run is split at
    its longest section among the next MAX_SHORT_RUN, which is carried as a plain section:
    in such traffic the sections are all of one size, and a plain section that short is
    still exact (the series branch of section.py), only without the rigid-body cancellation
    that a section a thousand times shorter needs. (Its round-off is ~(span/L)³·eps: 5e-9 of
    the frequency for 8 cm on a 30 m span, 1e-11 for the 40 cm of two-lane traffic.)"""
    if not short.any():
        return
    for i, j in _runs(short):
        while j - i + 1 > MAX_SHORT_RUN:
            window = np.arange(i + 1, i + MAX_SHORT_RUN + 1)
            k = int(window[np.argmax(length_m[window])])
            short[k] = False
            i = k + 1


#: (row, column) of every entry of a 4×4 and a 2×2 block, row-major.
_PAIRS_4 = (np.repeat(np.arange(4), 4), np.tile(np.arange(4), 4))
_PAIRS_2 = (np.repeat(np.arange(2), 2), np.tile(np.arange(2), 2))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of consecutive True entries of ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(),
                    (np.flatnonzero(edges == -1) - 1).tolist()))


def _node_groups(wheel_node: np.ndarray, no_cut: np.ndarray) -> np.ndarray:
    """The group of each node: runs of consecutive nodes, as many and as small as allowed.

    A cut before node k starts a new group there. The system is block tridiagonal if every
    vehicle's two wheel nodes a < b lie in one group or in neighbouring ones, i.e. if at most
    one cut falls in (a, b]; ``no_cut[k]`` forbids a cut before node k (inside a run of short
    sections). Scanning along the deck, a cut is made wherever it is allowed: after a cut at
    p, the next may come at k only beyond every wheel b of a vehicle with a < p. In dense or
    interleaved traffic (two lanes, a jam) the groups stay about one wheelbase long, where
    merging every node between a vehicle's wheels into one group chained overlapping vehicles
    into a single group the length of the queue (a dense block: O(n³) per trial frequency).
    """
    nn = no_cut.size
    # reach[k] = the furthest wheel b of the vehicles with a < k (the prefix maximum).
    reach = np.full(nn + 1, -1, dtype=np.int64)
    if wheel_node.size:
        a = wheel_node.min(axis=1)
        b = wheel_node.max(axis=1)
        both = (a >= 0) & (a != b)
        np.maximum.at(reach, a[both] + 1, b[both])
        reach = np.maximum.accumulate(reach)
    cut = np.zeros(nn, dtype=bool)
    last = 0
    for k in range(1, nn):
        if not no_cut[k] and k > reach[last]:
            cut[k] = True
            last = k
    return np.cumsum(cut)


#: Relative shifts of ω tried, in turn, where a root is an exactly singular point (a pivot
#: exactly 0): the mode is solved for beside it (the kernel's ww_mode_vectors, -1 and -2).
SINGULAR_NUDGES = (1e-13, 1e-11)


def singular_note(omega: float, nudge: float) -> str:
    """The note for a mode solved at ω·(1 + nudge) beside an exactly singular root (rad/s)."""
    return f"K(ω) exactly singular at ω = {omega:.12g} rad/s; solved at ω·(1 + {nudge:g})"


def _nudge_notes(omegas: np.ndarray, special: np.ndarray) -> list[str]:
    """The notes for the kernel's solves beside exactly singular roots (``special`` −1, −2)."""
    return [singular_note(w, SINGULAR_NUDGES[-code - 1]) for w, code in zip(omegas, special)
            if code < 0]


@dataclass(frozen=True)
class _ClassTables:
    """Per vehicle class (rows): rigid-ground ω² (rad²/s², (k, 4)), mass-normalised shapes
    ((k, 4, 4)), tyre stiffnesses (N/m, (k, 2)), masses (kg, kg·m², (k, 4)), the products of
    the shapes at the wheels ((k, 2, 2, 4)), and the distinct poles (rad/s, ascending)."""

    om2: np.ndarray
    phi: np.ndarray
    ka: np.ndarray
    mass: np.ndarray
    phiphi: np.ndarray
    poles: np.ndarray


_CLASS_TABLES: dict[tuple, _ClassTables] = {}


def _class_tables(keys: tuple, reps: list) -> _ClassTables:
    """The tables of the classes ``keys`` (their parameter keys, in order; ``reps`` one vehicle
    of each), cached: consecutive layouts of the same traffic share them."""
    tab = _CLASS_TABLES.get(keys)
    if tab is None:
        modes = [rigid_ground_modes(v) for v in reps]
        om2 = np.array([lam2 for lam2, _ in modes])
        phi = np.array([ph for _, ph in modes])
        ka = np.array([(v.tyre_stiffness_1, v.tyre_stiffness_2) for v in reps])
        mass = np.array([(v.wheel_mass_1, v.wheel_mass_2, v.body_mass, v.body_pitch_inertia)
                         for v in reps])
        phi_c = phi[:, :2, :]
        poles = np.sort(np.sqrt(np.clip(om2, 0.0, None)).ravel())
        poles = poles[np.concatenate(([True], np.diff(poles) > 0))]
        tab = _ClassTables(om2, phi, ka, mass, phi_c[:, :, None, :] * phi_c[:, None, :, :], poles)
        for a in (tab.om2, tab.phi, tab.ka, tab.mass, tab.phiphi, tab.poles):
            a.setflags(write=False)
        if len(_CLASS_TABLES) >= 256:      # bounded: a long run meets many class sets
            _CLASS_TABLES.clear()
        _CLASS_TABLES[keys] = tab
    return tab


class CountingSystem:
    """The condensed, block-tridiagonal form of one layout, ready to be evaluated at batches of ω.

    Attributes:
        layout: the layout.
        n_groups, block_size: number of node groups and the largest group's size (the numpy
            path pads every block to it; the kernel does not).
        max_group_size: the same (the kernel sizes its work arrays to it).
        n_unknowns: unknowns of the condensed system (the length of ``solve`` vectors).
        short_sections: how many sections are carried in rigid-link unknowns.
        vehicle_poles_rad_s: the distinct rigid-ground frequencies of the vehicles in the
            model (rad/s, ascending; empty without vehicles), where the condensed vehicle
            stiffness has its poles.
    """

    def __init__(self, layout: Layout):
        if KERNEL == "missing":
            raise BridgeModalError(MISSING)
        self.layout = layout
        self._c_args: _Layout | None = None
        self._c_shapes: _Shapes | None = None
        self.vehicle_poles_rad_s = np.zeros(0)
        self._nv = len(layout.vehicles)
        self._L = layout.section_length_m
        self._EI = layout.section_flexural_rigidity
        self._m = layout.section_mass_per_length
        # The index maps: by the kernel when it is built (a third of the time), else by numpy
        # (the reference; test_kernels checks that both give the same maps).
        if _KERNEL is None or not self._index_compiled(layout):
            self._index_numpy(layout)
        if self._nv:
            self._vehicle_classes(layout)

    def _index_numpy(self, layout: Layout) -> None:
        """The layout's index maps (everything that does not depend on ω), by numpy."""
        nn = layout.n_nodes
        L = layout.section_length_m
        parent, kind, merge_into_prev = _short_trees(layout, L)
        self.short_sections = int(np.count_nonzero(kind))
        group = _node_groups(layout.wheel_node, merge_into_prev)
        n_groups = int(group[-1]) + 1
        w_local, t_local, fill = _local_numbering(layout, group, n_groups)
        s = int(fill.max())
        self.n_groups, self.block_size = n_groups, s
        self.max_group_size = s
        #: Number of unknowns of the condensed system (without padding).
        self.n_unknowns = int(fill.sum())
        self._group, self._w_local, self._t_local = group, w_local, t_local
        goff = np.concatenate([[0], np.cumsum(fill)[:-1]])
        ell = _slope_scales(L, nn)
        w_terms, t_terms = _node_terms(layout, parent, w_local, t_local, ell)
        M = max([1] + [len(t) for t in w_terms.values()] + [len(t) for t in t_terms.values()])
        w_fac = np.where(w_local >= 0, 1.0, 0.0)
        own_w_pack = _pack(nn, M, w_local, w_fac, {})
        own_t_pack = _pack(nn, M, t_local, 1.0 / ell, {})
        self._w_terms = _pack(nn, M, w_local, w_fac, w_terms)
        self._t_terms = _pack(nn, M, t_local, 1.0 / ell, t_terms)

        # Numpy storage: padded D blocks then E blocks (E[g] couples group g to g+1), per batch
        # element. The kernel lays out its own, unpadded, per trial frequency.
        d_size = n_groups * s * s
        self._group_sizes = np.ascontiguousarray(fill, dtype=np.int64)
        self._stride = d_size + max(n_groups - 1, 0) * s * s
        self._cond_index = (goff, group)
        sec_node, sec_loc, sec_fac = _section_dofs(kind, nn, self._w_terms, self._t_terms,
                                                   own_w_pack, own_t_pack)
        ra, ca = _PAIRS_4
        (self._sec_flat, self._sec_where, self._sec_scale, self._sec_id,
         self._sec_comp) = _expand(group, s, sec_node, sec_loc, sec_fac, ra, ca)
        self._sec_kind = kind
        self._pad_flat = _padding(s, fill, n_groups)
        nv = self._nv
        if nv:
            wheel_node, wheel_loc, wheel_fac = _wheel_dofs(layout, self._w_terms,
                                                           self._t_terms)
            ia, ib = _PAIRS_2
            (self._veh_flat, self._veh_where, self._veh_scale, self._veh_id,
             combo) = _expand(group, s, wheel_node, wheel_loc, wheel_fac, ia, ib)
            self._veh_comp = (2 * ia[combo] + ib[combo]).astype(np.int64)   # keff component
            # For the kernel's explicit treatment of a vehicle mode near its pole: each
            # wheel's terms (group, local index, factor) and the host group of the vehicle's
            # extra unknowns (the later of its wheels' groups).
            tg = np.where(wheel_loc >= 0, group[wheel_node], -1)
            self._wheel_terms = (np.ascontiguousarray(tg, dtype=np.int64),
                                 np.ascontiguousarray(np.where(wheel_loc >= 0, wheel_loc, 0),
                                                      dtype=np.int64),
                                 np.ascontiguousarray(np.where(wheel_loc >= 0, wheel_fac, 0.0)))
            self._host_group = np.ascontiguousarray(tg.reshape(nv, -1).max(axis=1),
                                                    dtype=np.int64)
            self._veh_flat0 = self._kernel_flat(self._veh_where)
        self._sec_flat0 = self._kernel_flat(self._sec_where)

    def _index_compiled(self, layout: Layout) -> bool:
        """The same index maps as ``_index_numpy``, by the kernel (``ww_index_maps``); False
        if it refused the layout (then numpy builds them)."""
        nn, nv = layout.n_nodes, self._nv
        ns = nn - 1
        L = np.ascontiguousarray(self._L, dtype=float)
        x = np.ascontiguousarray(layout.node_x_m, dtype=float)
        sup = np.ascontiguousarray(layout.node_is_support, dtype=np.int64)
        span = np.ascontiguousarray(np.array(layout.bridge.spans)[layout.section_span],
                                    dtype=float)
        wn = np.ascontiguousarray(layout.wheel_node, dtype=np.int64).reshape(nv, 2)
        woff = np.ascontiguousarray(layout.wheel_offset_m, dtype=float).reshape(nv, 2)
        sz = np.zeros(8, dtype=np.int64)
        args = [nn, _addr(x), _addr(sup), _addr(L), _addr(span), nv,
                _addr(wn), _addr(woff), SHORT_SECTION, MAX_SHORT_RUN, _addr(sz)]
        if _kernel().index(*args, None, None) != 0:
            return False
        ng, M, s, n_se, n_ve, n_pad = (int(v) for v in sz[:6])
        ints, floats = _index_fields(ns, nn, ng, M, n_se, n_ve, nv, n_pad)
        ib = np.empty(sum(n for _, n in ints), dtype=np.int64)
        fb = np.empty(sum(n for _, n in floats))
        if _kernel().index(*args, _addr(ib), _addr(fb)) != 0:
            return False
        i, f = _fields(ib, ints), _fields(fb, floats)
        Wn, Wl, Tn, Tl = (i[k].reshape(nn, M) for k in ("Wn", "Wl", "Tn", "Tl"))
        Wf, Tf = (f[k].reshape(nn, M) for k in ("Wf", "Tf"))
        self._sec_kind = i["sec_kind"]
        self.short_sections = int(sz[7])
        self.n_groups, self.block_size, self.max_group_size = ng, s, s
        self.n_unknowns = int(sz[6])
        self._group, self._w_local, self._t_local = i["group"], i["w_local"], i["t_local"]
        self._w_terms, self._t_terms = (Wn, Wl, Wf), (Tn, Tl, Tf)
        fill = i["fill"]
        self._group_sizes = fill
        self._stride = ng * s * s + max(ng - 1, 0) * s * s
        self._cond_index = (np.concatenate([[0], np.cumsum(fill)[:-1]]), i["group"])
        self._sec_id, self._sec_comp, self._sec_flat = i["se_id"], i["se_comp"], i["se_flat"]
        self._sec_where = [i["se_g"], i["se_a"], i["se_b"], i["se_same"]]
        self._sec_scale, self._sec_flat0 = f["se_scale"], i["se_flat0"]
        self._pad_flat = i["pad"]
        if nv:
            self._veh_id, self._veh_comp, self._veh_flat = i["ve_id"], i["ve_comp"], i["ve_flat"]
            self._veh_where = [i["ve_g"], i["ve_a"], i["ve_b"], i["ve_same"]]
            self._veh_scale, self._veh_flat0 = f["ve_scale"], i["ve_flat0"]
            shape = (nv, 2, 2 * M)
            self._wheel_terms = (i["wt_g"].reshape(shape), i["wt_l"].reshape(shape),
                                 f["wt_f"].reshape(shape))
            self._host_group = i["host"]
        return True

    def _vehicle_classes(self, layout: Layout) -> None:
        """Each vehicle's rigid-ground modes, tyre stiffnesses and masses, for the
        condensation (per class: traffic repeats a few classes many times)."""
        index: dict[tuple, int] = {}
        reps: list = []                    # one vehicle of each class
        which: list[int] = []
        for v in layout.vehicles:
            k = index.get(v.parameter_key)
            if k is None:
                k = index[v.parameter_key] = len(reps)
                reps.append(v)
            which.append(k)
        tab = _class_tables(tuple(index), reps)
        which_arr = np.array(which)
        self.vehicle_poles_rad_s = tab.poles
        om2, phi_all, ka = tab.om2[which_arr], tab.phi[which_arr], tab.ka[which_arr]
        #: Per vehicle in the model: ω² of its rigid-ground modes (rad²/s², (nv, 4)), the
        #: mass-normalised shapes ((nv, 4, 4), columns) and the tyre stiffnesses (N/m).
        self.vehicle_modes = (om2, phi_all, ka)
        #: Per vehicle: wheel masses, body mass (kg) and pitch inertia (kg·m²), (nv, 4).
        self.vehicle_masses = tab.mass[which_arr]
        self._ka, self._om2 = ka, om2
        # F carries det A = det M_vv · Π (ω_k² − ω²); the constant factor is dropped.
        self._phiphi = tab.phiphi[which_arr]                                  # (nv, 2, 2, 4)
        self._phi_wheels = phi_all[:, :2, :]                              # (nv, 2, 4)

    def node_values(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Physical node deflections w (m) and slopes θ (rad) from vectors of stored unknowns.

        Args:
            x: (..., n_unknowns) in the kernel's compact numbering.

        Returns:
            ``(w, θ)``, each (..., nodes).
        """
        goff, group = self._cond_index

        def combine(terms):
            node, loc, fac = terms
            idx = goff[group[node]] + np.clip(loc, 0, None)
            vals = x[..., idx] * np.where(loc >= 0, fac, 0.0)
            return vals.sum(axis=-1)

        return combine(self._w_terms), combine(self._t_terms)

    def evaluate(self, omegas: np.ndarray) -> Evaluation:
        """J(ω) and F(ω) at a batch of trial frequencies (rad/s), by the compiled kernel when
        it is built, else by numpy (same numbers; see ``_wwkernel.c``)."""
        w = np.ascontiguousarray(np.atleast_1d(np.asarray(omegas, dtype=float)))
        if _KERNEL is not None:
            return self._call(w, None)[0]
        return self.evaluate_numpy(w)

    def _kernel_flat(self, where: list[np.ndarray]) -> np.ndarray:
        """The kernel's flat storage index of each entry (group, row, column, same-group) when
        every block has its static size (no vehicle mode carried explicitly)."""
        g, a, b, same = where
        gs = self._group_sizes
        doff = np.concatenate([[0], np.cumsum(gs * gs)[:-1]])
        eoff = np.concatenate([[0], np.cumsum(gs[:-1] * gs[1:])[:-1]]) if gs.size > 1 \
            else np.zeros(1, np.int64)
        nxt = gs[np.minimum(g + 1, gs.size - 1)]
        flat = np.where(same != 0, doff[g] + a * gs[g] + b,
                        int(np.sum(gs * gs)) + eoff[np.minimum(g, eoff.size - 1)] + a * nxt + b)
        return np.ascontiguousarray(flat, dtype=np.int64)

    def _c_arguments(self) -> _Layout:
        if self._c_args is None:
            mu4 = (self._m / self._EI) ** 0.25
            short = np.concatenate([_SHORT_SERIES["R"].ravel(), _SHORT_SERIES["L"].ravel()])
            sg, sa, sb, ss = self._sec_where
            if self._nv:
                vg, va, vb, vs = self._veh_where
                tg, tl, tf = self._wheel_terms
                veh = (self._nv, self._om2, self._phiphi, self._ka,
                       vg.size, self._veh_id, self._veh_comp, vg, va, vb, vs, self._veh_scale,
                       self._veh_flat0,
                       tg.shape[-1], tg, tl, tf, self._host_group, self._phi_wheels)
            else:
                ei, ed = np.zeros(1, np.int64), np.zeros(1)
                veh = (0, ed, ed, ed, 0, ei, ei, ei, ei, ei, ei, ed, ei, 0, ei, ei, ed, ei, ed)
            gsize = self._group_sizes
            arrays = ((self._L.size, self._L, self._EI, mu4, self._sec_kind, short, _SERIES,
                       sg.size, self._sec_id, self._sec_comp, sg, sa, sb, ss, self._sec_scale,
                       self._sec_flat0)
                      + veh + (self.n_groups, gsize, POLE_NEAR))
            keep = [np.ascontiguousarray(a) if isinstance(a, np.ndarray) else a for a in arrays]
            self._c_keep = keep
            # Plain addresses (the arrays are kept alive in _c_keep): ndarray.ctypes.data_as
            # builds reference cycles that pile up until a full garbage collection.
            self._c_args = _Layout(*[_addr(a) if isinstance(a, np.ndarray) else a
                                     for a in keep])
        return self._c_args

    def _call(self, w: np.ndarray, rhs: np.ndarray | None) -> tuple[Evaluation, np.ndarray | None]:
        nb = w.size
        count = np.empty(nb, dtype=np.int64)
        logf = np.empty(nb)
        signf = np.empty(nb)
        if rhs is None:
            nrhs, rhs_p, x, x_p = 0, None, None, None
        else:
            rhs = np.ascontiguousarray(rhs, dtype=float)
            nrhs = rhs.shape[-1]
            x = np.empty_like(rhs)
            rhs_p, x_p = _addr(rhs), _addr(x)
        rc = _kernel().evaluate(ctypes.byref(self._c_arguments()), nb, _addr(w), _addr(count),
                     _addr(logf), _addr(signf), nrhs, rhs_p, x_p)
        native.check(rc, "counting")
        return Evaluation(w, count, logf, signf), x

    def _evaluate_compiled(self, w: np.ndarray) -> Evaluation:
        return self._call(w, None)[0]

    @property
    def isolate(self) -> Callable[..., Isolated] | None:
        """The compiled isolation and polish of ``spectrum.find_roots`` (``isolate_roots``),
        or None on the numpy path."""
        return self.isolate_roots if _KERNEL is not None else None

    def isolate_roots(self, lo: Evaluation, hi: Evaluation, guesses: np.ndarray, j_stop: int,
                      tol: float, multiple_tol: float) -> Isolated:
        """Every root inside count-proved brackets, by the compiled kernel in one call.

        Args:
            lo, hi: the evaluations at the brackets' ends (rad/s; ascending, disjoint).
            guesses: root estimates (rad/s, ascending; a warm start's previous roots): each
                one-root piece starts from the first one inside it.
            j_stop: pieces of brackets with J(lo) ≥ this are skipped (the wanted modes).
            tol: relative width of the count-proved bracket that finishes each root.
            multiple_tol: a piece narrower than this (relative) still holding several roots
                is a repeated root.
        """
        n = lo.omega_rad_s.size
        cap = int(np.sum(hi.count - lo.count)) + 1
        root, top = np.empty(cap), np.empty(cap)
        mult, jtop = np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)
        n_out, stats = np.zeros(1, dtype=np.int64), np.zeros(5, dtype=np.int64)
        arrays = [np.ascontiguousarray(a, dtype=t) for a, t in (
            (lo.omega_rad_s, float), (hi.omega_rad_s, float), (lo.count, np.int64),
            (hi.count, np.int64), (lo.log_abs_f, float), (lo.sign_f, float),
            (hi.log_abs_f, float), (hi.sign_f, float), (guesses, float))]
        rc = _kernel().roots(ctypes.byref(self._c_arguments()), n,
                           *[_addr(a) for a in arrays[:8]], arrays[8].size,
                           _addr(arrays[8]), int(min(j_stop, 2 ** 62)),
                           tol, multiple_tol, 1000 + 400 * cap, cap,
                           _addr(root), _addr(mult), _addr(top),
                           _addr(jtop), _addr(n_out), _addr(stats))
        native.check(rc, "the root search")
        k = int(n_out[0])
        return Isolated(root[:k], mult[:k], top[:k], jtop[:k], int(stats[0]), int(stats[1]),
                        bool(stats[2]), int(stats[3]), int(stats[4]))

    def section_derivatives(self, omegas: np.ndarray) -> np.ndarray:
        """dF_k/dz of every section at each ω (rad/s), shape (nb, sections, 6): the kernel's
        ``section_derivatives``, else ``section.stiffness_derivatives`` (same numbers)."""
        w = np.ascontiguousarray(np.atleast_1d(np.asarray(omegas, dtype=float)))
        if _KERNEL is None:
            lam = frequency_parameter(w[:, None], self._L, self._EI, self._m)
            return stiffness_derivatives(lam)
        out = np.empty((w.size, self._L.size, 6))
        _KERNEL.derivatives(ctypes.byref(self._c_arguments()), w.size, _addr(w),
                            _addr(out))
        return out

    @property
    def decoupled_vehicles(self) -> np.ndarray:
        """Per vehicle: it touches the deck only over supports (each wheel off the deck or on
        a support node), so its own modes do not move the deck (bool, (vehicles,))."""
        lay = self.layout
        wn, off = lay.wheel_node, lay.wheel_offset_m
        grounded = (wn < 0) | (lay.node_is_support[np.clip(wn, 0, None)] & (off == 0))
        return grounded.all(axis=1)

    def _shape_arguments(self) -> "_Shapes":
        """The ``ww_shapes`` struct of this layout (built once; its arrays kept alive here)."""
        if self._c_shapes is None:
            lay, nv = self.layout, self._nv
            Wn, Wl, Wf = self._w_terms
            Tn, Tl, Tf = self._t_terms
            goff, group = self._cond_index
            if nv:
                lam2, phi, ka = self.vehicle_modes
                veh = (lay.wheel_node, lay.wheel_offset_m, lam2, phi, ka,
                       self.decoupled_vehicles.astype(np.int64))
                vmass = self.vehicle_masses
            else:
                ei, ed = np.zeros(1, np.int64), np.zeros(1)
                veh, vmass = (ei, ed, ed, ed, ed, ei), ed
            fields = ((lay.n_nodes, Wn.shape[1], Wn, Wl, Wf, Tn, Tl, Tf, group, goff, nv) + veh
                      + (lay.node_x_m, self._m, vmass))
            keep = [np.ascontiguousarray(a, dtype=np.int64 if a.dtype.kind in "biu" else float)
                    if isinstance(a, np.ndarray) else a for a in fields]
            self._c_shapes_keep = keep
            self._c_shapes = _Shapes(*[_addr(a) if isinstance(a, np.ndarray) else a
                                       for a in keep])
        return self._c_shapes

    def mode_vectors(self, omegas: np.ndarray, rhs: np.ndarray
                     ) -> tuple[np.ndarray, list[str]] | None:
        """Normalised mode vectors ``[w (m), θ (rad), Y (vehicle DOFs)]`` at simple roots, by
        the kernel (``ww_mode_vectors``): one inverse-iteration solve each with ``rhs``
        (roots × n_unknowns). None without the kernel, or where the general path of
        ``mode_shapes.condensed_null_vectors`` is needed (a vehicle on supports only at its
        own frequency; a value that is not finite).

        Returns:
            ((roots, 2·nodes + 4·vehicles), notes on roots solved beside an exactly singular
            point).
        """
        if _KERNEL is None:
            return None
        w = np.ascontiguousarray(np.atleast_1d(np.asarray(omegas, dtype=float)))
        rhs = np.ascontiguousarray(rhs, dtype=float)
        out = np.empty((w.size, 2 * self.layout.n_nodes + 4 * self._nv))
        special = np.zeros(w.size, dtype=np.int64)
        rc = _KERNEL.modes(ctypes.byref(self._c_arguments()), ctypes.byref(self._shape_arguments()),
                           w.size, _addr(w), _addr(rhs), _addr(out),
                           _addr(special))
        native.check(rc, "the mode vectors")
        return None if (special > 0).any() else (out, _nudge_notes(w, special))

    def mode_set(self, omegas: np.ndarray, rhs: np.ndarray, x_m: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]] | None:
        """The modes at simple roots as ``mode_shapes.exact_modes`` reports them, by the kernel
        in one call (``ww_mode_set``): the mode vectors of :meth:`mode_vectors`, the deflection
        at the deck points ``x_m`` (m, ascending), the vehicles' DOFs, both scaled so that the
        largest translation is +1, and the deck's share of the kinetic energy. None where
        :meth:`mode_vectors` would be.

        Returns:
            ``(deflection (roots, points) in m, vehicle DOFs (roots, vehicles, 4) in m and rad,
            bridge energy fraction (roots,), notes)``.
        """
        if _KERNEL is None:
            return None
        w = np.ascontiguousarray(np.atleast_1d(np.asarray(omegas, dtype=float)))
        rhs = np.ascontiguousarray(rhs, dtype=float)
        xs = np.ascontiguousarray(x_m, dtype=float)
        defl = np.empty((w.size, xs.size))
        vdofs = np.empty((w.size, self._nv, 4))
        fraction = np.empty(w.size)
        special = np.zeros(w.size, dtype=np.int64)
        rc = _KERNEL.mode_set(ctypes.byref(self._c_arguments()),
                              ctypes.byref(self._shape_arguments()), w.size, _addr(w),
                              _addr(rhs), xs.size, _addr(xs), _addr(defl),
                              _addr(vdofs), _addr(fraction), _addr(special))
        native.check(rc, "the mode set")
        return None if (special > 0).any() else (defl, vdofs, fraction,
                                                  _nudge_notes(w, special))

    def solve(self, omegas: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
        """Solve the condensed system K_eff(ω) x = rhs at each ω, or None without the kernel.

        Args:
            omegas: (nb,) rad/s.
            rhs: (nb, n_unknowns, nrhs) in the kernel's group-local, scaled unknowns.
        """
        if _KERNEL is None:
            return None
        w = np.ascontiguousarray(np.atleast_1d(np.asarray(omegas, dtype=float)))
        return self._call(w, rhs)[1]

    def evaluate_numpy(self, omegas: np.ndarray) -> Evaluation:
        """J(ω) and F(ω) by numpy and block cyclic reduction (the reference path)."""
        w = np.atleast_1d(np.asarray(omegas, dtype=float))
        nb = w.size
        ng, s = self.n_groups, self.block_size
        lam = frequency_parameter(w[:, None], self._L, self._EI, self._m)
        F, dsc = stiffness_functions(lam)
        j0 = clamped_count(lam, dsc).sum(axis=1)
        log_f = np.log(np.abs(dsc)).sum(axis=1)
        sign_f = np.prod(np.sign(dsc), axis=1)

        # Section entries from F1…F6 (see section.section_stiffness_matrices for the layout).
        L, EI = self._L, self._EI
        a, b, c = EI / L ** 3, EI / L ** 2, EI / L
        F1, F2, F3, F4, F5, F6 = np.moveaxis(F, -1, 0)
        k11, k12, k13, k14 = a * F1, b * F2, -a * F4, b * F5
        k22, k23, k24, k34 = c * F3, -b * F5, c * F6, -b * F2
        Ks = np.stack([k11, k12, k13, k14, k12, k22, k23, k24,
                       k13, k23, k11, k34, k14, k24, k34, k22], axis=-1)
        for code, name in ((1, "R"), (2, "L")):
            short = np.flatnonzero(self._sec_kind == code)
            if short.size:
                Ks[:, short, :] = short_section_matrices(lam[:, short], L[short], EI[short],
                                                         name).reshape(nb, short.size, 16)
        vals = [(Ks[:, self._sec_id, self._sec_comp] * self._sec_scale).ravel()]
        offsets = (np.arange(nb) * self._stride)[:, None]
        idx: list[np.ndarray] = [(self._sec_flat[None, :] + offsets).ravel()]
        idx.append((self._pad_flat[None, :] + offsets).ravel())
        vals.append(np.ones(nb * self._pad_flat.size))

        if self._nv:
            w2 = w ** 2
            gap = self._om2[None, :, :] - w2[:, None, None]          # (nb, nv, 4)
            j0 = j0 + np.count_nonzero(gap < 0, axis=(1, 2))
            with np.errstate(divide="ignore"):
                log_f = log_f + np.log(np.abs(gap)).sum(axis=(1, 2))
                rgap = 1.0 / gap
            sign_f = sign_f * np.prod(np.sign(gap), axis=(1, 2))
            # (A⁻¹)_ab = Σ_k φ_ak φ_bk / (ω_k² − ω²) for the two wheel DOFs.
            ainv = (self._phiphi[None] * rgap[:, :, None, None, :]).sum(-1)
            ka = self._ka
            keff = -(ka[None, :, :, None] * ka[None, :, None, :]) * ainv
            keff[:, :, 0, 0] += ka[None, :, 0]
            keff[:, :, 1, 1] += ka[None, :, 1]
            kv = keff.reshape(nb, self._nv, 4)[:, self._veh_id, self._veh_comp]
            vals.append((kv * self._veh_scale).ravel())
            idx.append((self._veh_flat[None, :] + offsets).ravel())

        store = np.bincount(np.concatenate(idx), weights=np.concatenate(vals),
                            minlength=nb * self._stride).reshape(nb, self._stride)
        d_size = ng * s * s
        D = store[:, :d_size].reshape(nb, ng, s, s)
        E = store[:, d_size:].reshape(nb, max(ng - 1, 0), s, s)
        with np.errstate(divide="ignore", invalid="ignore"):
            neg, logdet, sign = _cyclic_reduction(D, E)
        return Evaluation(w, j0 + neg, log_f + logdet, sign_f * sign)


def sample_shapes(beta: np.ndarray, L: np.ndarray, ends: np.ndarray, at: np.ndarray,
                  xs: np.ndarray) -> np.ndarray | None:
    """Deflections (modes × samples) at local coordinates ``xs`` (m) in sections ``at`` from
    the sections' end values, by the kernel (``ww_sample_shapes``), or None without it.

    Args:
        beta: β = (m ω² / EI)^¼ of each (mode, section), 1/m.
        L: section lengths (m).
        ends: (modes, sections, 4) end values w1, θ1, w2, θ2 (m, rad).
        at, xs: each sample's section and local coordinate (m).
    """
    if _KERNEL is None:
        return None
    beta, L, ends = (np.ascontiguousarray(a, dtype=float) for a in (beta, L, ends))
    at = np.ascontiguousarray(at, dtype=np.int64)
    xs = np.ascontiguousarray(xs, dtype=float)
    nm, nh = beta.shape
    out = np.empty((nm, xs.size))
    rc = _KERNEL.sample(nm, nh, _addr(beta), _addr(L), _addr(ends), xs.size,
                        _addr(at), _addr(xs), _addr(out))
    native.check(rc, "shape sampling")
    return out


# ---- the numpy index maps, piece by piece (CountingSystem._index_numpy) ------------------
Terms = dict[int, list[tuple[int, int, float]]]


def _short_trees(layout: Layout, L: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Short sections (< SHORT_SECTION of their span) are carried in rigid-link unknowns
    (section.short_section_matrices). Each run of consecutive short sections forms a tree
    rooted at its support, if it has one, else at its leftmost node; every other node of the
    run is a child whose own unknowns are its deformation relative to its parent, the
    neighbour towards the root. (Parent per node, −1 for none; kind per section: 0 plain, 1
    child right, 2 child left; the nodes merged into the previous one's group.)"""
    nn, ns = layout.n_nodes, L.size
    span_len = np.array(layout.bridge.spans)[layout.section_span]
    short = L < SHORT_SECTION * span_len
    _bound_short_runs(short, L)
    parent = np.full(nn, -1, dtype=np.int64)
    kind = np.zeros(ns, dtype=np.int64)
    merge_into_prev = np.zeros(nn, dtype=bool)
    for i, j in _runs(short) if short.any() else ():
        lo, hi = i, j + 1                              # nodes lo..hi
        sup = [k for k in range(lo, hi + 1) if layout.node_is_support[k]]
        root = sup[0] if sup else lo
        stop_r = sup[1] if len(sup) > 1 else hi + 1    # a second support starts anew
        for k in range(root + 1, stop_r):
            parent[k], kind[k - 1] = k - 1, 1
        for k in range(lo, root):
            parent[k], kind[k] = k + 1, 2
        merge_into_prev[lo + 1:hi + 1] = True
    return parent, kind, merge_into_prev


def _local_numbering(layout: Layout, group: np.ndarray, n_groups: int
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local numbering of the free unknowns inside each group: w (if free), θ for each node
    (for a child node: its deformation w and θ). (w's local index, −1 at a support; θ's; the
    unknowns per group.)"""
    free_w = ~layout.node_is_support
    per_node = 1 + free_w.astype(np.int64)
    start = np.cumsum(per_node) - per_node                 # first unknown of each node
    first_of_group = np.flatnonzero(np.concatenate(([True], np.diff(group) != 0)))
    local = start - start[first_of_group][group]
    w_local = np.where(free_w, local, -1).astype(np.int64)
    t_local = (local + free_w).astype(np.int64)
    fill = np.bincount(group, weights=per_node, minlength=n_groups).astype(np.int64)
    return w_local, t_local, fill


def _slope_scales(L: np.ndarray, nn: int) -> np.ndarray:
    """Slopes are scaled by the node's shorter neighbouring section (a congruence: inertia and
    roots unchanged) so that the pivots of one block are of one order of magnitude; powers of
    two, so that the scaling itself is exact. (m, per node.)"""
    ell = np.empty(nn)
    ell[0], ell[-1] = L[0], L[-1]
    if nn > 2:
        ell[1:-1] = np.minimum(L[:-1], L[1:])
    return np.exp2(np.round(np.log2(ell)))


def _node_terms(layout: Layout, parent: np.ndarray, w_local: np.ndarray, t_local: np.ndarray,
                ell: np.ndarray) -> tuple[Terms, Terms]:
    """Every physical w and θ of a child node as a sum of terms factor × stored unknown, each
    unknown named by (node, local index): its parent's carried rigidly plus its own
    deformation. (w terms, θ terms, per child node.)"""
    def own_w(k: int) -> list[tuple[int, int, float]]:
        return [(k, int(w_local[k]), 1.0)] if w_local[k] >= 0 else []

    def own_t(k: int) -> list[tuple[int, int, float]]:
        return [(k, int(t_local[k]), 1.0 / float(ell[k]))]

    w_terms: Terms = {}
    t_terms: Terms = {}

    def terms(k: int) -> tuple[list, list]:
        """Term lists of node k (only children differ from their own unknowns)."""
        p_ = parent[k]
        if p_ < 0:
            return own_w(k), own_t(k)
        if k not in w_terms:
            pw, pt = terms(int(p_))
            e = layout.node_x_m[k] - layout.node_x_m[p_]
            w_terms[k] = pw + [(n_, l_, f_ * e) for n_, l_, f_ in pt] + own_w(k)
            t_terms[k] = pt + own_t(k)
        return w_terms[k], t_terms[k]

    for node in np.flatnonzero(parent >= 0):
        terms(int(node))
    return w_terms, t_terms


def _pack(nn: int, M: int, own_loc: np.ndarray, own_fac: np.ndarray | float,
          special: Terms) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Term lists as (node, local index, factor) arrays (nodes, M): each node's own unknown,
    or its ``special`` list."""
    node = np.zeros((nn, M), dtype=np.int64)
    node[:, 0] = np.arange(nn)
    loc = np.full((nn, M), -1, dtype=np.int64)
    loc[:, 0] = own_loc
    fac = np.zeros((nn, M))
    fac[:, 0] = own_fac
    for r, tl in special.items():
        node[r], loc[r], fac[r] = 0, -1, 0.0
        for m_, (n_, l_, f_) in enumerate(tl):
            node[r, m_], loc[r, m_], fac[r, m_] = n_, l_, f_
    return node, loc, fac


def _expand(group: np.ndarray, s: int, dof_node: np.ndarray, dof_loc: np.ndarray,
            dof_fac: np.ndarray, rows: np.ndarray, cols: np.ndarray):
    """Entries (rows × cols of a small matrix per element) spread over their terms; returns,
    for the kept ones (unused terms and the lower copy of inter-group couplings are dropped),
    the flat storage index in the padded numpy layout, the kernel's (group, row, column,
    same-group) — it lays out its blocks itself —, the factor, and which element and
    component each came from."""
    d_size = (int(group[-1]) + 1) * s * s
    # The valid terms of every (element, dof), compressed in order: most dofs have one term,
    # so pairing only what exists avoids an (elements × pairs × M × M) mask.
    n_el, n_dof, _ = dof_loc.shape
    valid = dof_loc >= 0
    t_node, t_loc, t_fac = dof_node[valid], dof_loc[valid], dof_fac[valid]
    cnt = valid.sum(axis=-1)                                  # (elements, dofs)
    first = np.concatenate([[0], np.cumsum(cnt.ravel())[:-1]]).reshape(n_el, n_dof)
    n_comp = rows.size
    cr, cc = cnt[:, rows].ravel(), cnt[:, cols].ravel()       # per (element, comp)
    n_pair = cr * cc
    pair = np.repeat(np.arange(n_el * n_comp), n_pair)
    k = np.arange(pair.size) - np.repeat(np.cumsum(n_pair) - n_pair, n_pair)
    elem, comp = pair // n_comp, pair % n_comp
    ia = first[elem, rows[comp]] + k // cc[pair]
    ib = first[elem, cols[comp]] + k % cc[pair]
    na, nb_ = t_node[ia], t_node[ib]
    keep = group[nb_] >= group[na]
    ia, ib, elem, comp = ia[keep], ib[keep], elem[keep], comp[keep]
    factor = t_fac[ia] * t_fac[ib]
    loc_a, loc_b = t_loc[ia], t_loc[ib]
    ga, gb = group[t_node[ia]], group[t_node[ib]]
    same = ga == gb
    flat = np.where(same, (ga * s + loc_a) * s + loc_b, d_size + (ga * s + loc_a) * s + loc_b)
    where = (ga, loc_a, loc_b, same)
    return (flat, [np.ascontiguousarray(a, dtype=np.int64) for a in where], factor,
            elem.astype(np.int64), comp.astype(np.int64))


def _section_dofs(kind: np.ndarray, nn: int, w_pack, t_pack, own_w_pack, own_t_pack
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 4 unknowns of each section (w, θ at its left and right node), each a term list:
    (node, local index, factor), (sections, 4, M). A short section's child end enters by its
    own deformation unknowns only."""
    left = np.arange(nn - 1)
    right = left + 1
    Wn, Wl, Wf = w_pack
    Tn, Tl, Tf = t_pack
    On, Ol, Of = own_w_pack
    Qn, Ql, Qf = own_t_pack
    sec_node = np.stack([Wn[left], Tn[left], Wn[right], Tn[right]], axis=1)  # (ns, 4, M)
    sec_loc = np.stack([Wl[left], Tl[left], Wl[right], Tl[right]], axis=1)
    sec_fac = np.stack([Wf[left], Tf[left], Wf[right], Tf[right]], axis=1)
    for sel, end in ((kind == 1, right), (kind == 2, left)):
        idx = np.flatnonzero(sel)
        if idx.size:
            slot = 2 if end is right else 0
            e_ = end[idx]
            sec_node[idx, slot], sec_loc[idx, slot], sec_fac[idx, slot] = On[e_], Ol[e_], Of[e_]
            sec_node[idx, slot + 1], sec_loc[idx, slot + 1], sec_fac[idx, slot + 1] = \
                Qn[e_], Ql[e_], Qf[e_]
    return sec_node, sec_loc, sec_fac


def _padding(s: int, fill: np.ndarray, n_groups: int) -> np.ndarray:
    """Padding of the numpy layout: the flat indices of a unit diagonal on unused block
    positions."""
    short_by = s - fill
    g_pad = np.repeat(np.arange(n_groups), short_by)
    p_pad = fill[g_pad] + np.arange(g_pad.size) - np.repeat(np.cumsum(short_by) - short_by,
                                                            short_by)
    return ((g_pad * s + p_pad) * s + p_pad).astype(np.int64)


def _wheel_dofs(layout: Layout, w_pack, t_pack) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each tyre acts on w + e·θ of its node (rigid arm, e = wheel offset), each of which is a
    term list: the 2×2 condensed stiffness in wheel space spreads over those terms. (node,
    local index, factor), (vehicles, 2, 2M)."""
    Wn, Wl, Wf = w_pack
    Tn, Tl, Tf = t_pack
    wn = layout.wheel_node
    nodes = np.clip(wn, 0, None)
    on = (wn >= 0)[..., None]
    e = layout.wheel_offset_m[..., None]
    wheel_node = np.concatenate([Wn[nodes], Tn[nodes]], axis=-1)        # (nv, 2, 2M)
    wheel_loc = np.where(on, np.concatenate([Wl[nodes], np.where(e != 0, Tl[nodes], -1)],
                                            axis=-1), -1)
    wheel_fac = np.concatenate([Wf[nodes], e * Tf[nodes]], axis=-1)
    return wheel_node, wheel_loc, wheel_fac


def _index_fields(ns: int, nn: int, ng: int, M: int, n_se: int, n_ve: int, nv: int,
                  n_pad: int) -> tuple[list[tuple[str, int]], list[tuple[str, int]]]:
    """The integer and float outputs of ``ww_index_maps``, (name, length) in the order the
    kernel writes them (``_wwkernel.c``): the sections' kinds, the node groups and local
    indices, the fill per group, the condensed deflection and slope terms, the section and
    vehicle entries (element, component, group, row, column, same-group, flat index, first
    flat index), the wheel terms, each vehicle's host group, the padding."""
    entries = ("id", "comp", "g", "a", "b", "same", "flat", "flat0")
    ints = ([("sec_kind", ns), ("group", nn), ("w_local", nn), ("t_local", nn), ("fill", ng)]
            + [(k, nn * M) for k in ("Wn", "Wl", "Tn", "Tl")]
            + [(f"se_{k}", n_se) for k in entries] + [(f"ve_{k}", n_ve) for k in entries]
            + [("wt_g", nv * 4 * M), ("wt_l", nv * 4 * M), ("host", nv), ("pad", n_pad)])
    floats = [("Wf", nn * M), ("Tf", nn * M), ("se_scale", n_se), ("ve_scale", n_ve),
              ("wt_f", nv * 4 * M)]
    return ints, floats


def _fields(buf: np.ndarray, fields: list[tuple[str, int]]) -> dict[str, np.ndarray]:
    """``buf`` cut into the named consecutive ``fields`` ((name, length) each)."""
    out: dict[str, np.ndarray] = {}
    at = 0
    for name, n in fields:
        out[name] = buf[at:at + n]
        at += n
    assert at == buf.size, "the kernel's output layout and _index_fields disagree"
    return out


def _cyclic_reduction(D: np.ndarray, E: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inertia (negative count), ln|det| and sign of det of block-tridiagonal symmetric
    matrices, a batch at once. ``D``: (batch, N, s, s) diagonal blocks; ``E``: (batch, N−1, s, s),
    ``E[:, g]`` the block coupling group g (rows) to g+1 (columns)."""
    nb = D.shape[0]
    pivots = []
    while True:
        N = D.shape[1]
        if N == 1:
            pivots.append(_small_ldl_inverse(D)[1].reshape(nb, -1))
            break
        inv, piv = _small_ldl_inverse(D[:, 1::2])
        pivots.append(piv.reshape(nb, -1))
        n_odd = inv.shape[1]
        n_down = (N - 1) // 2                           # odd groups with an even group below
        Dn = D[:, 0::2].copy()
        # Odd group 2m+1 couples to even m above (E[2m]) and even m+1 below (E[2m+1]).
        Eu = E[:, 0::2]
        Pu = Eu @ inv
        Dn[:, :n_odd] -= Pu @ np.swapaxes(Eu, -1, -2)
        Ed = E[:, 1::2]
        Pd = inv[:, :n_down] @ Ed
        Dn[:, 1:n_down + 1] -= np.swapaxes(Ed, -1, -2) @ Pd
        E = -(Eu[:, :n_down] @ Pd)
        D = Dn
    P = np.concatenate(pivots, axis=1)
    neg = np.count_nonzero(P < 0, axis=1)
    logdet = np.log(np.abs(P)).sum(axis=1)
    sign = np.prod(np.sign(P), axis=1)
    return neg, logdet, sign


def _addr(a: np.ndarray) -> int:
    """The address of a C-contiguous array's data, for the kernel's pointer arguments.
    ``a.ctypes.data`` builds an object per call (~1.2 µs; a node re-solve passes ~100
    pointers); a ctypes view of a writable buffer costs a third of that."""
    try:
        # (numpy's stubs do not declare the buffer protocol ndarray has.)
        return ctypes.addressof(ctypes.c_char.from_buffer(a))  # type: ignore[arg-type]
    except (TypeError, ValueError, BufferError):     # read-only, or empty
        return a.ctypes.data


#: The kernel's calling convention (``ww_abi_version`` in ``_wwkernel.c``).
ABI_VERSION = 8
_P, _I, _D = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double


class _Layout(ctypes.Structure):
    """``ww_layout`` of ``_wwkernel.c``: a layout's static arguments, field for field."""

    _fields_ = [
        ("ns", _I), ("L", _P), ("EI", _P), ("mu4", _P), ("sec_kind", _P),
        ("short_series", _P), ("series", _P),
        ("n_se", _I), ("se_sec", _P), ("se_comp", _P), ("se_g", _P), ("se_a", _P),
        ("se_b", _P), ("se_same", _P), ("se_scale", _P), ("se_flat0", _P),
        ("nv", _I), ("om2", _P), ("phiphi", _P), ("ka", _P),
        ("n_ve", _I), ("ve_veh", _P), ("ve_comp", _P), ("ve_g", _P), ("ve_a", _P),
        ("ve_b", _P), ("ve_same", _P), ("ve_scale", _P), ("ve_flat0", _P),
        ("n_terms", _I), ("wt_g", _P), ("wt_l", _P), ("wt_f", _P), ("host", _P),
        ("phi_w", _P),
        ("ng", _I), ("gsize", _P), ("pole_near", _D)]


class _Shapes(ctypes.Structure):
    """``ww_shapes`` of ``_wwkernel.c``: what a layout's modes need, field for field."""

    _fields_ = [
        ("nn", _I), ("M", _I), ("Wn", _P), ("Wl", _P), ("Wf", _P), ("Tn", _P), ("Tl", _P),
        ("Tf", _P), ("group", _P), ("goff", _P),
        ("nv", _I), ("wn", _P), ("woff", _P), ("lam2", _P), ("phi", _P), ("ka", _P),
        ("decoupled", _P), ("node_x", _P), ("mpl", _P), ("vmass", _P)]


@dataclass(frozen=True)
class _Kernel:
    """The counting kernel's entry points (``_wwkernel.c``), each returning 0 or an error
    code (``native.ERRORS``)."""

    evaluate: Callable[..., int]        # ww_evaluate_layout: count, ln|det|, sign, solves
    modes: Callable[..., int]           # ww_mode_vectors: null vectors of the roots
    mode_set: Callable[..., int]        # ww_mode_set: deflections, vehicle DOFs, fractions
    index: Callable[..., int]           # ww_index_maps: a layout's index maps
    roots: Callable[..., int]           # ww_roots: bracketing and polishing in windows
    derivatives: Callable[..., int]     # ww_section_derivatives: dF/dω² per section
    sample: Callable[..., int]          # ww_sample_shapes: shapes at deck points


def _load_kernel(lib: Path | None = None) -> _Kernel | None:
    """The compiled kernel (``lib``, by default ``_wwkernel`` + this interpreter's extension
    suffix, built by ``setup.py``), or None: not built, built for another calling convention
    (a stale library from before a change of ``_wwkernel.c``), or ``BRIDGE_MODAL_KERNEL=numpy``
    (see ``core/native.py``)."""
    if lib is None:
        lib = native.library_path(Path(__file__).resolve().parent, "_wwkernel")
    layout, shapes = ctypes.POINTER(_Layout), ctypes.POINTER(_Shapes)
    fns = native.load(lib, "ww_abi_version", ABI_VERSION, {
        "evaluate": ("ww_evaluate_layout", ctypes.c_int,
                     [layout, _I, _P, _P, _P, _P, _I, _P, _P]),
        "modes": ("ww_mode_vectors", ctypes.c_int, [layout, shapes, _I, _P, _P, _P, _P]),
        "mode_set": ("ww_mode_set", ctypes.c_int,
                     [layout, shapes, _I, _P, _P, _I, _P, _P, _P, _P, _P]),
        "index": ("ww_index_maps", ctypes.c_int,
                  [_I, _P, _P, _P, _P, _I, _P, _P, _D, _I, _P, _P, _P]),
        "roots": ("ww_roots", ctypes.c_int,
                  [layout, _I] + [_P] * 8 + [_I, _P] + [_I, _D, _D, _I, _I] + [_P] * 6),
        "derivatives": ("ww_section_derivatives", ctypes.c_int, [layout, _I, _P, _P]),
        "sample": ("ww_sample_shapes", ctypes.c_int, [_I, _I, _P, _P, _P, _I, _P, _P, _P]),
    })
    return None if fns is None else _Kernel(**fns)


_KERNEL = _load_kernel()


def _kernel() -> _Kernel:
    """The compiled kernel, where a caller has chosen it (KERNEL == "compiled")."""
    assert _KERNEL is not None, "the compiled counting kernel is not loaded"
    return _KERNEL
#: Which implementation ``CountingSystem`` uses: "compiled"; "numpy", the reference the tests
#: hold the kernel to, only when asked for (BRIDGE_MODAL_KERNEL=numpy); or "missing": the
#: kernel is not built, and a solve refuses to start (:data:`MISSING`) rather than run the
#: reference unasked — it is several times slower and, in a few degenerate layouts (ten equal
#: spans, wheels a hair apart), short of the kernel's 1e-10 agreement.
KERNEL = "compiled" if _KERNEL is not None else "numpy" if native.forced_numpy() else "missing"
#: What a solve says when the kernel is missing.
MISSING = ("solver: the compiled counting kernel (bridge_modal/core/_wwkernel) is not built or "
           "is stale; build it with `make install` (or `python setup.py build_ext --inplace`), "
           "or set BRIDGE_MODAL_KERNEL=numpy for the slower numpy reference")
