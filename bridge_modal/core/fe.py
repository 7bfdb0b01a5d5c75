"""Finite-element solver, independent of the exact one: the cross-check and a user option.

Like the paper's FEA (Sect. 5.2.1): the deck is meshed with Hermite-cubic Euler–Bernoulli beam
elements with consistent mass (two DOFs per node, w and θ = dw/dx), every vehicle contributes its
four DOFs with the stiffness and mass of ``vehicle.py``, coupled through its tyres to the deck
node under each wheel (every wheel and support is a mesh node, so no interpolation is needed),
and ``K x = ω² M x`` is solved. Unlike the paper, the bridge is not reduced to its first few
modes (that truncation is where its 0.003–0.09 % differences come from); the full mesh is kept.

The eigenproblem is solved by shift-invert Lanczos (``scipy.sparse.linalg.eigsh``) about a shift
below the lowest mode, which keeps the low, vehicle-dominated modes accurate; a dense generalized
``eigh`` loses digits there as the mesh is refined. Its completeness is checked by Sylvester's law
on ``K − σ M`` (the number of FE eigenvalues below σ is its number of negative pivots), computed
with the same block elimination as the exact count. FE frequencies converge from above as h⁴.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from bridge_modal.core.layout import Layout, build_layout
from bridge_modal.core.model import Scenario
from bridge_modal.core.results import BRIDGE_DOMINATED_FRACTION, Mode, ModalResult
from bridge_modal.core.vehicle import vehicle_matrices


def hermite_element_matrices(L: np.ndarray, EI: np.ndarray, m: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
    """Hermite beam element stiffness (N/m, N, N·m) and consistent mass (kg, kg·m, kg·m²),
    (n, 4, 4), DOFs (w1, θ1, w2, θ2), for element lengths ``L`` (m), EI (N·m²), m (kg/m)."""
    L = L[:, None, None]
    k = np.array([[12, 6, -12, 6], [6, 4, -6, 2], [-12, -6, 12, -6], [6, 2, -6, 4]], float)
    lp = np.array([[0, 1, 0, 1], [1, 2, 1, 2], [0, 1, 0, 1], [1, 2, 1, 2]], float)
    mm = np.array([[156, 22, 54, -13], [22, 4, 13, -3], [54, 13, 156, -22], [-13, -3, -22, 4]],
                  float)
    K = EI[:, None, None] / L ** 3 * k * L ** lp
    M = m[:, None, None] * L / 420.0 * mm * L ** lp
    return K, M


def beam_dofs(is_support: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """DOF numbers of a Hermite beam mesh: (w, θ) per node in node order, a support dropping
    its w. Returns (w_dof with −1 at supports, t_dof, number of DOFs)."""
    support = np.asarray(is_support, bool)
    w_count = np.cumsum(~support) - (~support)          # free w's before each node
    w_dof = np.where(support, -1, np.arange(support.size) + w_count)
    t_dof = np.arange(support.size) + np.cumsum(~support)
    return w_dof.astype(np.int64), t_dof.astype(np.int64), int(support.size + (~support).sum())


class FEModel:
    """Assembled FE matrices of one layout.

    Attributes:
        layout: the layout the mesh refines.
        node_x_m: mesh node positions (m).
        K, M: sparse stiffness and mass (CSR), free DOFs only.
    """

    def __init__(self, layout: Layout, max_element_length_m: float):
        self.layout = layout
        # Refine every section into equal elements no longer than the limit.
        xs = [layout.node_x_m[:1]]
        is_support = [layout.node_is_support[:1]]
        layout_node_mesh = [0]
        for i, L in enumerate(layout.section_length_m):
            n_el = max(1, int(math.ceil(L / max_element_length_m - 1e-9)))
            pts = layout.node_x_m[i] + L * np.arange(1, n_el + 1) / n_el
            pts[-1] = layout.node_x_m[i + 1]
            xs.append(pts)
            sup = np.zeros(n_el, bool)
            sup[-1] = layout.node_is_support[i + 1]
            is_support.append(sup)
            layout_node_mesh.append(layout_node_mesh[-1] + n_el)
        self.node_x_m = np.concatenate(xs)
        support = np.concatenate(is_support)
        nn = self.node_x_m.size
        self._layout_node_mesh = np.array(layout_node_mesh)
        # DOFs: (w, θ) per mesh node, then 4 per vehicle; supports drop w.
        w_dof, t_dof, k = beam_dofs(support)
        nv = len(layout.vehicles)
        v_dof = k + np.arange(4 * nv).reshape(nv, 4)
        self.n = k + 4 * nv
        self.w_dof, self.t_dof, self.v_dof = w_dof, t_dof, v_dof

        span_of = np.repeat(np.arange(layout.section_length_m.size),
                            np.diff(self._layout_node_mesh))
        Le = np.diff(self.node_x_m)
        Ke, Me = hermite_element_matrices(Le, layout.section_flexural_rigidity[span_of],
                                   layout.section_mass_per_length[span_of])
        self._elem_mass = layout.section_mass_per_length[span_of]
        left = np.arange(nn - 1)
        edofs = np.stack([w_dof[left], t_dof[left], w_dof[left + 1], t_dof[left + 1]], 1)
        rows, cols, kv, mv = [], [], [], []
        r = np.repeat(edofs, 4, axis=1)
        c = np.tile(edofs, (1, 4))
        keep = (r >= 0) & (c >= 0)
        rows.append(r[keep]); cols.append(c[keep])
        kv.append(Ke.reshape(-1, 16)[keep]); mv.append(Me.reshape(-1, 16)[keep])
        for iv, v in enumerate(layout.vehicles):
            Kv, Mv = vehicle_matrices(v)
            wn = layout.wheel_node[iv]
            wd = [w_dof[self._layout_node_mesh[j]] if j >= 0 else -1 for j in wn]
            d = np.array(wd + list(v_dof[iv]))
            rr = np.repeat(d, 6)
            cc = np.tile(d, 6)
            ok = (rr >= 0) & (cc >= 0)
            rows.append(rr[ok]); cols.append(cc[ok])
            kv.append(Kv.ravel()[ok]); mv.append(Mv.ravel()[ok])
        rows_a, cols_a = np.concatenate(rows), np.concatenate(cols)
        shape = (self.n, self.n)
        self.K = scipy.sparse.coo_matrix((np.concatenate(kv), (rows_a, cols_a)), shape).tocsr()
        self.M = scipy.sparse.coo_matrix((np.concatenate(mv), (rows_a, cols_a)), shape).tocsr()

    def count_below(self, omega: float) -> int:
        """Number of FE eigenvalues below ω (rad/s): by Sylvester's law, the number of negative
        eigenvalues of K − ω² M (dense; used for meshes up to a few thousand DOFs)."""
        A = (self.K - omega ** 2 * self.M).toarray()
        return int(np.count_nonzero(scipy.linalg.eigvalsh(A) < 0))


def default_element_length(layout: Layout, n_modes_hint: int) -> float:
    """A mesh fine enough for ~1e-6 relative accuracy up to the ``n_modes_hint``-th mode (m):
    at least 16 elements per span and per half wavelength of the highest wanted bridge mode."""
    total = float(layout.node_x_m[-1])
    half_wave = total / max(n_modes_hint, 1)
    return min(min(layout.bridge.spans) / 16.0, half_wave / 16.0)


def solve_fe(scenario: Scenario, *, modes: int | None = None,
             max_frequency_hz: float | None = None, max_element_length_m: float | None = None,
             n_samples: int = 201, verify_count: bool = True) -> ModalResult:
    """Natural frequencies and modes by FE (same result type as the exact solver).

    Args:
        scenario: bridge and vehicles.
        modes: number of lowest modes, or
        max_frequency_hz: every mode below this (Hz).
        max_element_length_m: mesh size; default :func:`default_element_length`.
        n_samples: deck points at which mode shapes are sampled.
        verify_count: check completeness with a Sylvester count (dense, up to 3000 DOFs).
    """
    # FE meshes the wheels where they are (no rigid-arm merging): it is the independent check.
    layout = build_layout(scenario, merge_tolerance_m=1e-9 * scenario.bridge.length_m)
    hint = modes if modes is not None else 20
    h = max_element_length_m or default_element_length(layout, hint)
    fe = FEModel(layout, h)
    sigma = -1.0
    n_dof = fe.n
    problems: list[str] = []
    next_val = math.nan
    if modes is not None:
        # A few more than asked: the completeness count sits between the last wanted and the
        # next one, and Lanczos is less likely to skip one of a close pair inside the range.
        k = min(modes + 4, n_dof - 2)
        vals, vecs = _eigs(fe, k, sigma)
        if vals.size > modes:
            next_val = float(vals[modes])
        vals, vecs = vals[:modes], vecs[:, :modes]
    else:
        assert max_frequency_hz is not None
        wmax = 2 * math.pi * max_frequency_hz
        k = 8
        while True:
            k = min(k, n_dof - 2)
            vals, vecs = _eigs(fe, k, sigma)
            if np.sqrt(max(vals[-1], 0)) > wmax or k >= n_dof - 2:
                break
            k *= 2
        keep = np.sqrt(np.clip(vals, 0, None)) < wmax
        vals, vecs = vals[keep], vecs[:, keep]
    omegas = np.sqrt(np.clip(vals, 0.0, None))
    limit, count, verified = math.nan, -1, False
    if verify_count and omegas.size and fe.n > 3000:
        problems.append(f"FE count not checked: {fe.n} DOFs is too many for the dense count")
        verify_count = False
    if verify_count and omegas.size:
        if max_frequency_hz is not None:
            limit = 2 * math.pi * max_frequency_hz
        elif math.isfinite(next_val):
            limit = float(math.sqrt(omegas[-1] * math.sqrt(max(next_val, 0.0))))
        else:
            limit = float(omegas[-1] * (1 + 1e-9))
        count = fe.count_below(limit)
        verified = count == omegas.size
        if not verified:
            problems.append(f"FE count below {limit:.6g} rad/s is {count}, "
                            f"{omegas.size} modes returned")
    mode_list = _fe_modes(fe, omegas, vecs, n_samples)
    return ModalResult(
        modes=tuple(mode_list), method="fe", count_verified=verified, count_limit_rad_s=limit,
        count_at_limit=count, vehicles_on_deck=tuple(v.id for v in layout.vehicles),
        vehicles_left_out={lo.id: lo.reason for lo in layout.left_out},
        wheels_on_ground=tuple(f"{vid}:{w}" for vid, w in layout.wheel_on_ground()),
        problems=tuple(problems), evaluations=0, warm_started=False)


def _eigs(fe: FEModel, k: int, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    # Shift-invert Lanczos even for small meshes: a dense generalized eigh has absolute errors
    # ~eps·ω²_max, which spoil the lowest (vehicle) modes by up to 1e-5 relative.
    if k >= fe.n - 1:
        vals, vecs = scipy.linalg.eigh(fe.K.toarray(), fe.M.toarray())
        return vals[:k], vecs[:, :k]
    vals, vecs = scipy.sparse.linalg.eigsh(fe.K.tocsc(), k=k, M=fe.M.tocsc(), sigma=sigma,
                                           which="LM", ncv=min(fe.n - 1, max(2 * k + 1, 40)))
    order = np.argsort(vals)
    return vals[order], vecs[:, order]


def _fe_modes(fe: FEModel, omegas: np.ndarray, vecs: np.ndarray, n_samples: int) -> list[Mode]:
    layout = fe.layout
    nv = len(layout.vehicles)
    x = np.linspace(0.0, fe.node_x_m[-1], n_samples)
    el = np.clip(np.searchsorted(fe.node_x_m, x, side="right") - 1, 0, fe.node_x_m.size - 2)
    Le = np.diff(fe.node_x_m)
    r = (x - fe.node_x_m[el]) / Le[el]
    n1 = 1 - 3 * r ** 2 + 2 * r ** 3
    n2 = Le[el] * (r - 2 * r ** 2 + r ** 3)
    n3 = 3 * r ** 2 - 2 * r ** 3
    n4 = Le[el] * (r ** 3 - r ** 2)
    vm = np.array([[v.wheel_mass_1, v.wheel_mass_2, v.body_mass, v.body_pitch_inertia]
                   for v in layout.vehicles]).reshape(-1, 4)
    out = []
    n_bridge = fe.n - 4 * nv
    for k, om in enumerate(omegas):
        u = vecs[:, k]
        w = np.where(fe.w_dof >= 0, u[np.clip(fe.w_dof, 0, None)], 0.0)
        th = u[fe.t_dof]
        defl = n1 * w[el] + n2 * th[el] + n3 * w[el + 1] + n4 * th[el + 1]
        ub = u.copy()
        ub[n_bridge:] = 0.0
        t_bridge = float(ub @ (fe.M @ ub))
        veh = u[fe.v_dof] if nv else np.zeros((0, 4))
        t_veh = float((veh ** 2 * vm).sum())
        frac = t_bridge / (t_bridge + t_veh)
        trans = np.concatenate([defl, veh[:, :3].ravel()])
        peak = trans[np.argmax(np.abs(trans))] or 1.0
        defl, veh = defl / peak, veh / peak
        out.append(Mode(
            omega_rad_s=float(om), frequency_hz=float(om / (2 * math.pi)),
            bridge_energy_fraction=frac,
            kind="bridge" if frac >= BRIDGE_DOMINATED_FRACTION else "vehicle",
            x_m=x, deflection=defl, vehicle_ids=tuple(v.id for v in layout.vehicles),
            vehicle_dofs=veh))
    return out


def modal_reduced_fe(scenario: Scenario, n_bridge_modes: int, element_length_m: float = 0.5
                     ) -> np.ndarray:
    """The paper's FE check (Sect. 5.2.1, Eqs. 58–60): natural frequencies (rad/s, ascending)
    of the FE bridge reduced to its first ``n_bridge_modes`` bare modes, coupled to the
    vehicles' physical DOFs.

    The deck is meshed as in :class:`FEModel` (the paper: 80 elements of 0.5 m on 2 × 20 m;
    wheels on the element grid keep the mesh uniform). Φ holds the first n mass-normalised
    bare-bridge FE modes; with T = diag(Φ, I) the coupled stiffness and mass become TᵀKT and
    TᵀMT — the modal bridge coordinates q and the vehicle DOFs u of Eq. (60), the tyres coupling
    them through the wheel points' modal displacements. The truncation to n modes is what
    limits this procedure: every frequency it gives lies above the full FE model's.
    """
    layout = build_layout(scenario)
    coupled = FEModel(layout, element_length_m)
    bare = FEModel(build_layout(Scenario(scenario.bridge)), element_length_m)
    nb = bare.n
    if coupled.n - 4 * len(layout.vehicles) != nb or not np.allclose(
            coupled.node_x_m, bare.node_x_m):
        raise ValueError("wheels must lie on the bare mesh's nodes (multiples of the element "
                         "length) for the modal reduction")
    if not 1 <= n_bridge_modes <= nb:
        raise ValueError(f"n_bridge_modes: must be in 1…{nb}, got {n_bridge_modes}")
    vals, phi = scipy.linalg.eigh(bare.K.toarray(), bare.M.toarray(),
                                  subset_by_index=[0, n_bridge_modes - 1])
    nv4 = coupled.n - nb
    T = np.zeros((coupled.n, n_bridge_modes + nv4))
    T[:nb, :n_bridge_modes] = phi
    T[nb:, n_bridge_modes:] = np.eye(nv4)
    K = T.T @ (coupled.K @ T)
    M = T.T @ (coupled.M @ T)
    w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
    return np.sqrt(np.maximum(w2, 0.0))
