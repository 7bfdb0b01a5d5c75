"""Vehicle–bridge interaction in time: the coupled equations and their Newmark integration.

Unknowns: the deck's modal coordinates q (``deck.py``) and, for every vehicle on the road, the
half-car's four DOFs y = (Y_t1, Y_t2, Y_b, θ) of ``core/vehicle.py``, measured from the
unstretched springs (so gravity appears as forces and the static sag is part of the motion).
Tyre i joins its wheel to the deck point under it, w_i = φ(x_i(t))ᵀ q, plus the road's
roughness r_i there: it stretches by Y_ti − w_i − r_i. This is moving stiffness coupling through
the element shape functions; the vehicle's masses ride on the tyre springs. A wheel off the deck
rests on rigid ground (φ = 0). With K_v the vehicle's 6×6 stiffness over (w1, w2, y)::

    q̈ + C_q q̇ + s(t)(Ω² − Σ_j d_j(t) G_j) q + Σ_v Φ_vᵀ (K_ww Φ_v q + K_wy y_v) = Q(t) − Σ_v Φ_vᵀ K_ww r_v
    M_y ÿ + C_y ẏ + K_yy y + K_yw Φ_v q = F_g − K_yw r_v

C_q = diag(2 ζ_k ω_k) (modal damping of the bare bridge), C_y the suspension dashpots, Q the
ambient load projected on the modes, F_g the vehicle's weight; s(t) and d_j(t) the temperature
scale and damage losses of ``environment.py``. The bridge's self-weight is left out: deflections
are measured from the deck under its own weight.

Integration: Newmark's average acceleration (β = 1/4, γ = 1/2; unconditionally stable, no
numerical damping, energy-conserving for a constant linear system) with the matrices of
t_{n+1}. Each step only the coupling changes. The vehicles are condensed onto their two
wheel points: their effective 4×4 block A = K_yy + (4/Δt²) M_y + (2/Δt) C_y is constant, so
A⁻¹, the 2×2 Schur complement S = K_ww − K_wy A⁻¹ K_yw and K_wy A⁻¹ are computed once per
vehicle. A step adds Φ_vᵀ S Φ_v to the deck's Nb×Nb matrix, solves it (Cholesky), and recovers
each vehicle from its own 4×4. Cost per step: O(Nb³/6 + vehicles·Nb²), no allocation.

Time-step rule (``choose_time_step``): Newmark's period error at ω is ≈ (ωΔt)²/12; Δt is the
largest divisor of the sample interval 1/fs that keeps it below 2.5e-4 (0.025 %) at
``accurate_up_to_hz`` (default three times the first bare frequency, at most 0.4·fs), and
Δt ≤ 1/(2 fs).

Two implementations of the step loop: :func:`steps_numpy` (the reference, plain numpy) and the
compiled ``_vbikernel.c`` (the same arithmetic in C); tests compare them.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import scipy.linalg

from bridge_modal.core import native
from bridge_modal.core.vehicle import vehicle_matrices
from bridge_modal.errors import BridgeModalError
from bridge_modal.twin.deck import DeckModes
from bridge_modal.twin.excitation import RoadProfiles

GRAVITY_M_S2 = 9.80665
#: Newmark period error allowed at the top of the accurate band.
PERIOD_ERROR = 2.5e-4


def choose_time_step(sample_rate_hz: float, accurate_up_to_hz: float) -> float:
    """The integration step (s): 1/(n·fs) with the smallest n ≥ 2 such that the Newmark
    period error (ωΔt)²/12 ≤ ``PERIOD_ERROR`` at ``accurate_up_to_hz``."""
    dt_max = math.sqrt(12.0 * PERIOD_ERROR) / (2 * math.pi * accurate_up_to_hz)
    n = max(2, math.ceil(1.0 / (sample_rate_hz * dt_max) - 1e-12))
    return 1.0 / (n * sample_rate_hz)


@dataclass
class VehicleSet:
    """Per-vehicle constants of the condensed step (arrays over all vehicles of the run)."""

    x0: np.ndarray        # wheel 1 at t = 0 (m)
    v: np.ndarray         # speed (m/s)
    wb: np.ndarray        # wheelbase (m)
    lane: np.ndarray      # roughness profile (int64)
    n_on: np.ndarray      # first step on the road (int64)
    n_off: np.ndarray     # first step off the road again (int64)
    kt: np.ndarray        # tyre stiffnesses (nv, 2), N/m
    Kv: np.ndarray        # 6×6 stiffness over (w1, w2, y) (nv, 6, 6)
    My: np.ndarray        # diag mass of y (nv, 4)
    Cy: np.ndarray        # dashpots on y (nv, 4, 4), N·s/m
    Fg: np.ndarray        # weight on y (nv, 4), N
    Ainv: np.ndarray      # (K_yy + a0 M + a1 C)⁻¹ (nv, 4, 4)
    S: np.ndarray         # K_ww − K_wy A⁻¹ K_yw (nv, 2, 2)
    BA: np.ndarray        # K_wy A⁻¹ (nv, 2, 4)
    B: np.ndarray         # K_wy (nv, 2, 4)
    Ksinv: np.ndarray     # K_yy⁻¹ (nv, 4, 4): static state on the ground

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return int(self.x0.size)


def vehicle_set(vehicles, dt: float, n_steps: int, deck_m: float, approach_m: float,
                gravity: bool) -> VehicleSet:
    """The constants of every vehicle of a run (``TwinVehicle`` list) for step ``dt`` (s)."""
    nv = len(vehicles)
    a0, a1 = 4.0 / dt ** 2, 2.0 / dt
    x0 = np.array([tv.vehicle.x for tv in vehicles], float)
    v = np.array([tv.speed_m_s for tv in vehicles], float)
    wb = np.array([tv.vehicle.wheelbase for tv in vehicles], float)
    lane = (v < 0).astype(np.int64)
    n_on = np.zeros(nv, np.int64)
    n_off = np.zeros(nv, np.int64)
    lo, hi = -approach_m, deck_m + approach_m
    for i in range(nv):
        if v[i] > 0:
            t_on, t_off = (lo - wb[i] - x0[i]) / v[i], (hi - x0[i]) / v[i]
        elif v[i] < 0:
            t_on, t_off = (x0[i] - hi) / -v[i], (x0[i] + wb[i] - lo) / -v[i]
        else:
            inside = x0[i] + wb[i] >= lo and x0[i] <= hi
            t_on, t_off = (0.0, math.inf) if inside else (math.inf, math.inf)
        n_on[i] = 0 if t_on <= 0 else (math.ceil(t_on / dt - 1e-9) if math.isfinite(t_on)
                                       else n_steps + 1)
        n_off[i] = (min(n_steps + 1, math.floor(t_off / dt + 1e-9) + 1)
                    if math.isfinite(t_off) else n_steps + 1)
        if n_on[i] >= n_off[i]:
            n_on[i] = n_off[i] = n_steps + 1
    Kv = np.zeros((nv, 6, 6))
    My = np.zeros((nv, 4))
    Cy = np.zeros((nv, 4, 4))
    Fg = np.zeros((nv, 4))
    for i, tv in enumerate(vehicles):
        K, M = vehicle_matrices(tv.vehicle)
        Kv[i] = K
        My[i] = np.diag(M)[2:]
        p = tv.vehicle
        s1a, s2a = p.cg_fraction * p.wheelbase, (1 - p.cg_fraction) * p.wheelbase
        for c, b in zip(tv.suspension_damping_n_s_m, (np.array([-1.0, 0.0, 1.0, -s1a]),
                                                      np.array([0.0, -1.0, 1.0, s2a]))):
            Cy[i] += c * np.outer(b, b)
        if gravity:
            Fg[i] = -GRAVITY_M_S2 * np.array([p.wheel_mass_1, p.wheel_mass_2, p.body_mass, 0.0])
    kt = np.stack([Kv[:, 0, 0], Kv[:, 1, 1]], 1) if nv else np.zeros((0, 2))
    Kyy = Kv[:, 2:, 2:]
    B = Kv[:, :2, 2:]
    A = Kyy + a0 * np.einsum("vi,ij->vij", My, np.eye(4)) + a1 * Cy
    Ainv = np.linalg.inv(A) if nv else np.zeros((0, 4, 4))
    Ksinv = np.linalg.inv(Kyy) if nv else np.zeros((0, 4, 4))
    BA = B @ Ainv
    S = np.einsum("vi,ij->vij", kt, np.eye(2)) - BA @ np.transpose(B, (0, 2, 1))
    return VehicleSet(x0, v, wb, lane, n_on, n_off, kt, Kv, My, Cy, Fg, Ainv, S, BA, B, Ksinv)


@dataclass
class State:
    """The integrator's state after step ``n`` (deck modal and vehicle DOFs, SI)."""

    n: int
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    y: np.ndarray     # (nv, 4)
    yd: np.ndarray
    ydd: np.ndarray


class System:
    """Everything a step needs: deck, vehicles, road, damping and step constants.

    Args:
        deck: the deck's modes.
        vehicles: :class:`VehicleSet`.
        road: the roughness profiles.
        damping: modal damping ratio of each retained mode (1), (Nb,).
        dt: time step (s).
        sensor_x_m: sensor positions (m).
    """

    def __init__(self, deck: DeckModes, vehicles: VehicleSet, road: RoadProfiles,
                 damping: np.ndarray, dt: float, sensor_x_m: np.ndarray):
        self.deck, self.veh, self.road, self.dt = deck, vehicles, road, dt
        self.lam = deck.omega_rad_s ** 2
        self.cq = 2.0 * damping * deck.omega_rad_s
        self.Ps = deck.shapes_at(sensor_x_m)
        self.a0, self.a1, self.a4 = 4.0 / dt ** 2, 2.0 / dt, 4.0 / dt

    # -- pieces shared by the initial state and the reference step -----------------------

    def wheels(self, idx: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Φ at the wheels (na, 2, Nb) and the roughness under them (na, 2), m."""
        V = self.veh
        X = (V.x0[idx] + V.v[idx] * t)[:, None] + np.stack([np.zeros(idx.size), V.wb[idx]], 1)
        phi = self.deck.shapes_at(X.ravel()).reshape(idx.size, 2, self.deck.n_modes)
        r = self.road.at(np.repeat(V.lane[idx], 2).reshape(-1, 2), X)
        return phi, r

    def deck_stiffness(self, scale: float, dmg: np.ndarray) -> np.ndarray:
        """s·(Ω² − Σ d_j G_j), (Nb, Nb)."""
        K = np.diag(self.lam)
        if dmg.size:
            K = K - np.einsum("z,zkl->kl", dmg, self.deck.damage_g)
        return scale * K

    def energy(self, st: State, active: np.ndarray, t: float, scale: float,
               dmg: np.ndarray) -> float:
        """Mechanical energy (J): deck kinetic + strain, vehicles kinetic + springs + height."""
        e = 0.5 * st.qd @ st.qd + 0.5 * st.q @ self.deck_stiffness(scale, dmg) @ st.q
        if active.size:
            V = self.veh
            phi, r = self.wheels(active, t)
            z = np.concatenate([np.einsum("vak,k->va", phi, st.q) + r, st.y[active]], 1)
            e += 0.5 * np.einsum("vi,vi->", V.My[active], st.yd[active] ** 2)
            e += 0.5 * np.einsum("vi,vij,vj->", z, V.Kv[active], z)
            e -= np.einsum("vi,vi->", V.Fg[active], st.y[active])
        return float(e)

    def initial_state(self, Q0: np.ndarray, scale: float, dmg: np.ndarray, rest: bool) -> State:
        """The state at t = 0: static equilibrium of the loaded deck (or everything at rest,
        undeformed, with the accelerations the unbalanced forces give)."""
        V, nb = self.veh, self.deck.n_modes
        on = np.flatnonzero(V.n_on == 0)
        phi, r = self.wheels(on, 0.0)
        Kd = self.deck_stiffness(scale, dmg)
        y = np.zeros((V.n, 4))
        q = np.zeros(nb)
        Kww = V.Kv[on, :2, :2]
        B = V.B[on]
        if not rest:
            # Static condensation with A = K_yy: the same Schur form as a step, a0 = a1 = 0.
            Ks = V.Ksinv[on]
            rv = V.Fg[on] - np.einsum("vai,va->vi", B, r)
            S0 = Kww - B @ Ks @ np.transpose(B, (0, 2, 1))
            D = Kd + np.einsum("vak,vab,vbl->kl", phi, S0, phi)
            rhs = -np.einsum("vak,vab,vb->k", phi, Kww, r) - np.einsum(
                "vak,vai,vij,vj->k", phi, B, Ks, rv)
            q = scipy.linalg.solve(D, rhs, assume_a="pos")
            w = np.einsum("vak,k->va", phi, q)
            y[on] = np.einsum("vij,vj->vi", Ks, rv - np.einsum("vai,va->vi", B, w))
        w = np.einsum("vak,k->va", phi, q)
        # Accelerations from the unbalanced forces (zero at static equilibrium but for Q0).
        fy = V.Fg[on] - np.einsum("vai,va->vi", B, w + r) - np.einsum(
            "vij,vj->vi", V.Kv[on, 2:, 2:], y[on])
        fq = Q0 - Kd @ q - np.einsum("vak,va->k", phi,
                                     np.einsum("vab,vb->va", Kww, w + r)
                                     + np.einsum("vai,vi->va", B, y[on]))
        ydd = np.zeros((V.n, 4))
        ydd[on] = fy / V.My[on]
        return State(0, q, np.zeros(nb), fq, y, np.zeros((V.n, 4)), ydd)

    def activate(self, st: State, idx: np.ndarray, t: float) -> None:
        """Put vehicles ``idx`` entering the road at time t in static equilibrium on the ground
        (their wheels are off the deck there)."""
        if idx.size == 0:
            return
        V = self.veh
        _, r = self.wheels(idx, t)
        rv = V.Fg[idx] - np.einsum("vai,va->vi", V.B[idx], r)
        st.y[idx] = np.einsum("vij,vj->vi", V.Ksinv[idx], rv)
        st.yd[idx] = 0.0
        st.ydd[idx] = 0.0


def steps_numpy(sys: System, st: State, Q: np.ndarray, scale: np.ndarray, dmg: np.ndarray,
                acc: np.ndarray, defl: np.ndarray, energy: np.ndarray) -> None:
    """Advance ``st`` by ``len(Q)`` steps (reference implementation); the outputs of step
    n0+1+i go to row i of ``acc``, ``defl`` (sensor acceleration m/s², deflection m) and
    ``energy`` (J). ``Q`` (m, Nb) modal ambient forces, ``scale`` (m,), ``dmg`` (m, zones)."""
    V, dt = sys.veh, sys.dt
    a0, a1, a4 = sys.a0, sys.a1, sys.a4
    eye_part = a0 + a1 * sys.cq
    for i in range(Q.shape[0]):
        n = st.n
        t1 = (n + 1) * dt
        if n > 0:       # vehicles entering the road now start static on the ground
            sys.activate(st, np.flatnonzero(V.n_on == n), n * dt)
        act = np.flatnonzero((V.n_on <= n) & (n + 1 < V.n_off))
        phi, r = sys.wheels(act, t1)
        y, yd, ydd = st.y[act], st.yd[act], st.ydd[act]
        rv = (V.Fg[act] + V.My[act] * (a0 * y + a4 * yd + ydd)
              + np.einsum("vij,vj->vi", V.Cy[act], a1 * y + yd)
              - np.einsum("vai,va->vi", V.B[act], r))
        D = sys.deck_stiffness(scale[i], dmg[i]) + np.diag(eye_part)
        D += np.einsum("vak,vab,vbl->kl", phi, V.S[act], phi)
        rhs = (Q[i] + a0 * st.q + a4 * st.qd + st.qdd + sys.cq * (a1 * st.q + st.qd)
               - np.einsum("vak,va->k", phi, V.kt[act] * r)
               - np.einsum("vak,vai,vi->k", phi, V.BA[act], rv))
        q1 = scipy.linalg.solve(D, rhs, assume_a="pos")
        w = np.einsum("vak,k->va", phi, q1)
        y1 = np.einsum("vij,vj->vi", V.Ainv[act], rv - np.einsum("vai,va->vi", V.B[act], w))
        st.qdd = a0 * (q1 - st.q) - a4 * st.qd - st.qdd
        st.qd = a1 * (q1 - st.q) - st.qd
        st.q = q1
        st.ydd[act] = a0 * (y1 - y) - a4 * yd - ydd
        st.yd[act] = a1 * (y1 - y) - yd
        st.y[act] = y1
        st.n = n + 1
        acc[i] = sys.Ps @ st.qdd
        defl[i] = sys.Ps @ st.q
        energy[i] = sys.energy(st, act, t1, scale[i], dmg[i])


# -- the compiled step loop ----------------------------------------------------------------

class _Sys(ctypes.Structure):
    """Mirror of ``vbi_system`` in ``_vbikernel.c`` (field order and types must match)."""

    _fields_ = [(name, ctypes.c_int64) for name in
                ("abi", "nb", "nv", "nz", "nk", "nn", "nr", "n")] + \
        [(name, ctypes.c_double) for name in ("dt", "road_x0", "road_dx")] + \
        [(name, ctypes.c_void_p) for name in (
            "lam", "cq", "G", "node_x", "phw", "pht", "Ps",
            "x0", "v", "wb", "lane", "n_on", "n_off",
            "kt", "Kv", "My", "Cy", "Fg", "Ainv", "S", "BA", "B", "Ksinv", "road",
            "q", "qd", "qdd", "y", "yd", "ydd", "work")]


ABI_VERSION = 1


def _load_kernel() -> Callable[..., int] | None:
    """``vbi_steps`` of the compiled step loop (``_vbikernel.c``, built by ``setup.py``), or
    None: the numpy path (see ``core/native.py``)."""
    fns = native.load(native.library_path(Path(__file__).resolve().parent, "_vbikernel"),
                      "vbi_abi_version", ABI_VERSION, {
                          "steps": ("vbi_steps", ctypes.c_int,
                                    [ctypes.POINTER(_Sys), ctypes.c_int64] +
                                    [ctypes.c_void_p] * 6)})
    return None if fns is None else fns["steps"]


_KERNEL = _load_kernel()
#: The step loop the twin runs by default: "compiled"; "numpy", the reference, only when
#: asked for (BRIDGE_MODAL_KERNEL=numpy, or ``simulate(kernel="numpy")``); or "missing": not
#: built, and a run refuses to start rather than take the slower reference unasked.
KERNEL = "compiled" if _KERNEL is not None else "numpy" if native.forced_numpy() else "missing"


class CompiledSteps:
    """The C step loop bound to one system and state (the state arrays are shared)."""

    def __init__(self, sys: System, st: State):
        V, d = sys.veh, sys.deck
        c = lambda a, dt=np.float64: np.ascontiguousarray(a, dtype=dt)  # noqa: E731
        nb, nv = d.n_modes, V.n
        self._keep = {
            "lam": c(sys.lam), "cq": c(sys.cq), "G": c(d.damage_g), "node_x": c(d.node_x_m),
            "phw": c(d.phi_w), "pht": c(d.phi_t), "Ps": c(sys.Ps),
            "x0": c(V.x0), "v": c(V.v), "wb": c(V.wb), "lane": c(V.lane, np.int64),
            "n_on": c(V.n_on, np.int64), "n_off": c(V.n_off, np.int64), "kt": c(V.kt),
            "Kv": c(V.Kv), "My": c(V.My), "Cy": c(V.Cy), "Fg": c(V.Fg), "Ainv": c(V.Ainv),
            "S": c(V.S), "BA": c(V.BA), "B": c(V.B), "Ksinv": c(V.Ksinv),
            "road": c(sys.road.values_m),
            "work": np.zeros(max(nb * nb, 32 * 32 + 64) + 3 * nb + (2 * nb + 7) * max(nv, 1) + 64),
        }
        self.st = st
        for name in ("q", "qd", "qdd", "y", "yd", "ydd"):
            arr = np.ascontiguousarray(getattr(st, name), dtype=np.float64)
            setattr(st, name, arr)
            self._keep[name] = arr
        s = _Sys()
        s.abi, s.nb, s.nv, s.nz = ABI_VERSION, nb, nv, d.damage_g.shape[0]
        s.nk, s.nn, s.nr, s.n = sys.Ps.shape[0], d.node_x_m.size, sys.road.values_m.shape[1], st.n
        s.dt, s.road_x0, s.road_dx = sys.dt, sys.road.x0_m, sys.road.dx_m
        for name, arr in self._keep.items():
            setattr(s, name, arr.ctypes.data)
        self._s = s

    def __call__(self, Q, scale, dmg, acc, defl, energy) -> None:
        """Advance by ``len(Q)`` steps, as :func:`steps_numpy`."""
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (Q, scale, dmg)]
        assert _KERNEL is not None          # (a _Compiled is made only when it is loaded)
        rc = _KERNEL(ctypes.byref(self._s), ctypes.c_int64(Q.shape[0]),
                     *[a.ctypes.data for a in arrays], acc.ctypes.data, defl.ctypes.data,
                     energy.ctypes.data)
        if rc != 0:
            raise BridgeModalError(f"twin: the coupled system lost positive definiteness at "
                                   f"step {self._s.n + 1} ({native.explain(rc)}): a stiffness "
                                   "went negative")
        self.st.n = int(self._s.n)
