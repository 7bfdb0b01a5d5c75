"""Mode shapes of the exact model and the bridge energy fraction.

Paper, Sect. 4: the shape belongs to the null vector of the system matrix at a root. Here the
null vector of the assembled dynamic stiffness K(ω*) (``assembly.py``; vehicles not condensed,
so their amplitudes come out directly) is found by one inverse-iteration solve with the banded
LU; a root of multiplicity k gets a k-dimensional null space from k + 1 right-hand sides.
Inside each section the deflection is rebuilt exactly from its end values (Eq. 3, in the
well-conditioned basis sin βξ, cos βξ, e^{−βξ}, e^{−β(L−ξ)}), all sections and modes at once.

The bridge energy fraction is the bridge's share of the mode's kinetic energy,
``∫ m φ² dx / (∫ m φ² dx + Σ_vehicles (m_t1 Y_t1² + m_t2 Y_t2² + m_b Y_b² + I_b θ²))``, the
deck integral from each section's end values in closed form, ``−dᵀ (∂K/∂ω²) d``
(``deck_kinetic_energy``); the deflection on the sample grid is evaluated by the kernel
(``counting.sample_shapes``), with the numpy functions here as its reference.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from bridge_modal.core.assembly import DynamicStiffness
from bridge_modal.core.counting import (SINGULAR_NUDGES, CountingSystem, sample_shapes,
                                        singular_note)
from bridge_modal.core.layout import Layout
from bridge_modal.core.results import BRIDGE_DOMINATED_FRACTION, Mode
from bridge_modal.core.section import stiffness_derivatives


def null_vectors(ds: DynamicStiffness, omegas: np.ndarray, multiplicity: np.ndarray,
                 rng: np.random.Generator) -> tuple[np.ndarray, list[str]]:
    """Null-space basis of K(ω) at each distinct root, physical units, one row per mode.

    ``omegas`` are the roots with repeated roots repeated; a root of multiplicity k gets k
    orthonormal vectors. Returns the (modes, n) array and notes on nudged solves."""
    b = ds.half_bandwidth
    starts = _distinct(omegas)
    distinct = omegas[starts]
    bands = ds.evaluate(distinct)[0]
    notes: list[str] = []
    rows = []
    for k, i in enumerate(starts):
        m = int(multiplicity[i])
        # One inverse-iteration solve: K(ω*)⁻¹ amplifies the null space by ~1/rel_tol. A
        # repeated root takes one extra right-hand side, and an SVD picks its k directions.
        rhs = rng.standard_normal((ds.n, m + 1 if m > 1 else 1))
        band, nudge = bands[k].T, 0.0
        for nudge in (0.0,) + SINGULAR_NUDGES:
            if nudge:
                band = ds.evaluate(np.array([distinct[k] * (1.0 + nudge)]))[0][0].T
            _, _, x, info = lapack.dgbsv(b, b, np.array(band, order="F"), rhs)
            if info == 0 and np.all(np.isfinite(x)):
                break
        if nudge:
            notes.append(singular_note(distinct[k], nudge))
        x = x * ds.dofs.scale[:, None]
        if m == 1:
            rows.append(x[:, 0] / np.linalg.norm(x[:, 0]))
        else:
            u, _, _ = np.linalg.svd(x, full_matrices=False)
            rows.extend(u[:, :m].T)
    return np.array(rows), notes


def _distinct(omegas: np.ndarray) -> np.ndarray:
    return (np.flatnonzero(np.concatenate(([True], np.diff(omegas) != 0))) if omegas.size
            else np.zeros(0, int))


def condensed_null_vectors(cs: CountingSystem, omegas: np.ndarray, multiplicity: np.ndarray,
                           rng: np.random.Generator
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]] | None:
    """Mode vectors from the condensed system solved by the compiled kernel.

    The deck unknowns come from one inverse-iteration solve of K_eff(ω*) (block elimination
    along the deck, as in the count); each vehicle's DOFs follow from its own equations,
    ``Y = A⁻¹ diag(k_a) w_contact`` with ``A⁻¹ = Φ (Ω² − ω²)⁻¹ Φᵀ`` from its rigid-ground modes.
    A vehicle that touches the deck only over supports is decoupled: at its own frequency the
    mode is its rigid-ground mode and the deck is still.

    Returns ``(w, θ, Y, notes)`` with shapes (modes, nodes), (modes, nodes), (modes, vehicles, 4),
    or None when the kernel is not available. This is the general path: ``exact_modes`` takes
    simple roots to ``CountingSystem.mode_set`` first, which does all of it in one call.
    """
    layout = cs.layout
    starts = _distinct(omegas)
    nrhs = int(multiplicity.max()) + 1 if multiplicity.max() > 1 else 1
    rhs = rng.standard_normal((starts.size, cs.n_unknowns, nrhs))
    nv, nn = len(layout.vehicles), layout.n_nodes
    solved = _inverse_iteration(cs, omegas[starts], rhs)
    if solved is None:
        return None
    x, notes = solved
    # All distinct roots and right-hand sides at once: x is (roots, n_cond, nrhs). At a root
    # the solution is huge (that is the point of inverse iteration): rescale it first.
    with np.errstate(all="ignore"):
        x = x / np.max(np.abs(x), axis=1, keepdims=True)
    w, th = cs.node_values(np.swapaxes(x, 1, 2))                             # (d, r, nodes)
    w, th = np.swapaxes(w, 1, 2), np.swapaxes(th, 1, 2)                      # (d, nodes, r)
    y, hits = _vehicle_dofs(cs, omegas[starts], w, th, nrhs)
    flat = np.concatenate([w, th, y.reshape(starts.size, nv * 4, nrhs)], axis=1)  # (d, n, r)
    if not np.all(np.isfinite(flat[~hits.any(axis=(1, 2))])):
        return None
    V = np.array(_mode_rows(cs, flat, hits, multiplicity[starts], nn))
    return V[:, :nn], V[:, nn:2 * nn], V[:, 2 * nn:].reshape(V.shape[0], nv, 4), notes


def _inverse_iteration(cs: CountingSystem, omegas: np.ndarray, rhs: np.ndarray
                       ) -> tuple[np.ndarray, list[str]] | None:
    """The condensed system solved at each distinct root ``omegas`` (rad/s) for ``rhs``
    (roots, unknowns, right-hand sides); a root polished onto an exactly zero pivot is solved
    just beside it (noted). None without the kernel."""
    x = cs.solve(omegas, rhs)
    if x is None:
        return None
    notes: list[str] = []
    for k in map(int, np.flatnonzero(~np.all(np.isfinite(x), axis=(1, 2)))):
        # F = 0 there has no solve: solve just beside it, as null_vectors and the kernel do.
        for nudge in SINGULAR_NUDGES:
            xk = cs.solve(omegas[k:k + 1] * (1.0 + nudge), rhs[k:k + 1])
            if xk is not None and np.all(np.isfinite(xk[0])):
                x[k] = xk[0]
                notes.append(singular_note(omegas[k], nudge))
                break
    return x, notes


def _vehicle_dofs(cs: CountingSystem, omegas: np.ndarray, w: np.ndarray, th: np.ndarray,
                  nrhs: int) -> tuple[np.ndarray, np.ndarray]:
    """Each vehicle's DOFs from its own equations, ``Y = A⁻¹ diag(k_a) w_contact``, for the
    deck solutions ``w``, ``th`` (roots, nodes, rhs) at ``omegas`` (rad/s): (Y (roots, nv, 4,
    rhs); where a decoupled vehicle sits at its own frequency (roots, nv, 4))."""
    layout = cs.layout
    nv = len(layout.vehicles)
    if not nv:
        return np.zeros((omegas.size, 0, 4, nrhs)), np.zeros((omegas.size, 0, 4), dtype=bool)
    wn, off = layout.wheel_node, layout.wheel_offset_m
    lam2, phi, ka = cs.vehicle_modes        # (nv, 4), (nv, 4, 4), (nv, 2)
    decoupled = cs.decoupled_vehicles
    om2 = (omegas ** 2)[:, None, None]
    gap = lam2[None] - om2                                                   # (d, nv, 4)
    nodes = np.clip(wn, 0, None)
    with np.errstate(all="ignore"):
        wc = np.where((wn >= 0)[None, :, :, None],
                      w[:, nodes, :] + off[None, :, :, None] * th[:, nodes, :], 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.einsum("vak,dvar->dvkr", phi[:, :2, :], ka[None, :, :, None] * wc) \
            / gap[..., None]
    q = np.where(decoupled[None, :, None, None], 0.0, q)
    y = np.einsum("vik,dvkr->dvir", phi, q)                                  # (d, nv, 4, r)
    hits = decoupled[None, :, None] & (np.abs(gap) <= 1e-8 * om2)
    return y, hits


def _mode_rows(cs: CountingSystem, flat: np.ndarray, hits: np.ndarray, mult: np.ndarray,
               nn: int) -> list[np.ndarray]:
    """One mode vector per root and multiplicity ``mult`` from the solutions ``flat`` (roots,
    unknowns, rhs): a simple root's first solution, normalised; at a repeated root, or a
    decoupled vehicle at its own frequency, the vehicles' own modes and then an orthonormal
    basis of the rest of the solutions."""
    nv, nrhs = hits.shape[1], flat.shape[2]
    with np.errstate(all="ignore"):           # special roots' rows are not used
        simple = flat[:, :, 0] / np.linalg.norm(flat[:, :, 0], axis=1, keepdims=True)
    special = (mult > 1) | hits.any(axis=(1, 2))
    rows: list[np.ndarray] = []
    for k in range(flat.shape[0]):
        m = int(mult[k])
        if not special[k]:
            rows.append(simple[k])
            continue
        own = []
        for iv, kk in zip(*np.nonzero(hits[k])):
            yv = np.zeros((nv, 4))
            yv[iv] = cs.vehicle_modes[1][iv][:, kk]
            own.append(np.concatenate([np.zeros(2 * nn), yv.ravel()]))
        # The decoupled vehicles' own modes are modes at this root; the deck solutions
        # (inverse iteration) only fill what the multiplicity leaves.
        rows.extend(own[:m])
        if m > len(own):
            cand = np.array([flat[k, :, r] for r in range(nrhs)
                             if np.all(np.isfinite(flat[k, :, r]))])
            if own:
                o = np.array(own)
                cand = cand - (cand @ o.T) @ o
            _, _, vt = np.linalg.svd(cand, full_matrices=False)
            rows.extend(vt[:m - len(own)])
    return rows


def _section_coefficients(ends: np.ndarray, beta: np.ndarray, L: np.ndarray) -> np.ndarray:
    """Coefficients of ``sin βξ, cos βξ, e^{−βξ}, e^{−β(L−ξ)}`` for every section (…, 4)."""
    lam = beta * L
    e = np.exp(-lam)
    s, c = np.sin(lam), np.cos(lam)
    one, zero = np.ones_like(lam), np.zeros_like(lam)
    A = np.stack([np.stack([zero, one, one, e], -1),
                  np.stack([one, zero, -one, e], -1),
                  np.stack([s, c, e, one], -1),
                  np.stack([c, -s, -e, one], -1)], -2)
    rhs = np.stack([ends[..., 0], ends[..., 1] / beta, ends[..., 2], ends[..., 3] / beta], -1)
    # Sections with tiny βL use the Hermite cubic instead (see _shape_at); keep their
    # (nearly singular) systems out of the solve.
    tiny = (lam < 1e-3)[..., None, None]
    A = np.where(tiny, np.eye(4), A)
    rhs = np.where(tiny[..., 0], 0.0, rhs)
    return np.linalg.solve(A, rhs[..., None])[..., 0]


def _shape_at(coef: np.ndarray, ends: np.ndarray, beta: np.ndarray, L: np.ndarray,
              xi: np.ndarray) -> np.ndarray:
    """Deflection at local coordinates ``xi`` (same leading shape as ``coef[..., 0]``)."""
    bx = beta * xi
    exact = (coef[..., 0] * np.sin(bx) + coef[..., 1] * np.cos(bx)
             + coef[..., 2] * np.exp(-bx) + coef[..., 3] * np.exp(-beta * (L - xi)))
    # Where βL is tiny the exponential basis is ill-conditioned and the section is practically
    # static: use the Hermite cubic (error O((βL)⁴)).
    tiny = beta * L < 1e-3
    if not np.any(tiny):
        return exact
    r = xi / L
    herm = (ends[..., 0] * (1 - 3 * r ** 2 + 2 * r ** 3) + ends[..., 1] * L * (r - 2 * r ** 2 + r ** 3)
            + ends[..., 2] * (3 * r ** 2 - 2 * r ** 3) + ends[..., 3] * L * (r ** 3 - r ** 2))
    return np.where(tiny, herm, exact)


def deck_kinetic_energy(w: np.ndarray, th: np.ndarray, dF: np.ndarray, L: np.ndarray,
                        mpl: np.ndarray) -> np.ndarray:
    """∫ m φ² dx over the deck (kg·m², for φ in m) of each mode, from its node values alone.

    For the exact section shape between end values d, ``∫ m φ² dx = −dᵀ (∂K/∂ω²) d``
    (``section.stiffness_derivatives``): no quadrature, no shape, and exact where βL is tiny
    (short sections) as well as large.

    Args:
        w, th: node deflections (m) and slopes (rad), (modes, nodes).
        dF: dF_k/dz of each section in each mode, (modes, sections, 6)
            (``CountingSystem.section_derivatives`` or ``section.stiffness_derivatives``).
        L, mpl: section lengths (m) and masses per length (kg/m), (sections,).
    """
    w1, w2 = w[:, :-1], w[:, 1:]
    u1, u2 = th[:, :-1] * L, th[:, 1:] * L
    q = (dF[..., 0] * (w1 * w1 + w2 * w2) + dF[..., 2] * (u1 * u1 + u2 * u2)
         + 2.0 * (dF[..., 1] * (w1 * u1 - w2 * u2) - dF[..., 3] * w1 * w2
                  + dF[..., 4] * (w1 * u2 - u1 * w2) + dF[..., 5] * u1 * u2))
    return -(q @ (mpl * L))


#: Seed of the right-hand sides of inverse iteration: fixed, so that shapes (of repeated roots
#: above all) are reproducible.
START_SEED = 20240531
_START_POOL = np.zeros(0)


def start_vectors(n: int) -> np.ndarray:
    """The first ``n`` draws of the standard normal stream seeded with :data:`START_SEED`
    (what ``np.random.default_rng(START_SEED).standard_normal(n)`` gives), from a pool kept
    between calls: a generator costs more to build than a node's whole mode solve."""
    global _START_POOL
    if _START_POOL.size < n:
        _START_POOL = np.random.default_rng(START_SEED).standard_normal(max(n, 2 * _START_POOL.size,
                                                                            4096))
        _START_POOL.setflags(write=False)
    return _START_POOL[:n]


def exact_modes(layout: Layout, cs: CountingSystem | None, omegas: np.ndarray,
                multiplicity: np.ndarray, n_samples: int = 201) -> tuple[list[Mode], list[str]]:
    """Modes (shapes, vehicle amplitudes, energy fractions) at the given roots (rad/s).

    Args:
        layout: the layout.
        cs: its counting system, whose compiled kernel gives the null vectors; without it (or
            if it cannot) the uncondensed banded system is assembled and solved instead.
        omegas: roots, ascending, repeated roots repeated.
        multiplicity: multiplicity of each entry.
        n_samples: deck points at which the deflection is sampled (uniform, both ends included).
    """
    if omegas.size == 0:
        return [], []
    x = np.linspace(0.0, layout.node_x_m[-1], n_samples)
    got = None
    if cs is not None and int(multiplicity.max()) == 1:
        # Simple roots, the common case: the kernel does everything below in one call, with
        # the right-hand sides the general path would draw.
        got = cs.mode_set(omegas, start_vectors(omegas.size * cs.n_unknowns).reshape(
            omegas.size, cs.n_unknowns), x)
    if got is not None:
        defl, veh, fraction, problems = got
    else:
        defl, veh, fraction, problems = _general_modes(layout, cs, omegas, multiplicity, x)
    ids = tuple(v.id for v in layout.vehicles)
    modes = []
    for k in range(omegas.size):
        om = float(omegas[k])
        frac = float(fraction[k])
        modes.append(Mode(
            omega_rad_s=om,
            frequency_hz=om / (2.0 * np.pi),
            bridge_energy_fraction=frac,
            kind="bridge" if frac >= BRIDGE_DOMINATED_FRACTION else "vehicle",
            x_m=x,
            deflection=defl[k],
            vehicle_ids=ids,
            vehicle_dofs=veh[k],
            multiplicity=int(multiplicity[k]),
        ))
    return modes, problems


def _general_modes(layout: Layout, cs: CountingSystem | None, omegas: np.ndarray,
                   multiplicity: np.ndarray, x: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """What ``CountingSystem.mode_set`` gives (deflection at ``x``, vehicle DOFs, energy
    fraction) for any roots, repeated ones and decoupled vehicles included, and without the
    kernel: null vectors of the condensed system, else of the uncondensed banded one; then
    the energies, the sampled shapes and the scale here."""
    rng = np.random.default_rng(START_SEED)
    got = condensed_null_vectors(cs, omegas, multiplicity, rng) if cs is not None else None
    if got is not None:
        w, th, veh, problems = got
    else:
        ds = DynamicStiffness(layout)
        V, problems = null_vectors(ds, omegas, multiplicity, rng)
        dofs = ds.dofs
        w = np.where(dofs.node_w >= 0, V[:, np.clip(dofs.node_w, 0, None)], 0.0)
        th = V[:, dofs.node_theta]
        veh = V[:, dofs.vehicle.reshape(-1)].reshape(V.shape[0], -1, 4) if layout.vehicles \
            else np.zeros((V.shape[0], 0, 4))
    nm = w.shape[0]
    L = layout.section_length_m
    mpl = layout.section_mass_per_length
    beta = np.sqrt(omegas)[:, None] * (mpl / layout.section_flexural_rigidity)[None, :] ** 0.25
    beta = np.maximum(beta, 1e-300)
    dF = cs.section_derivatives(omegas) if cs is not None else stiffness_derivatives(beta * L)
    t_bridge = deck_kinetic_energy(w, th, dF, L, mpl)

    vm = np.array([[v.wheel_mass_1, v.wheel_mass_2, v.body_mass, v.body_pitch_inertia]
                   for v in layout.vehicles]).reshape(-1, 4)
    t_veh = (veh ** 2 * vm[None, :, :]).sum(axis=(1, 2))
    fraction = t_bridge / (t_bridge + t_veh)

    # Deflection on the sample grid, from the exact shape of the sections that hold samples.
    sec = np.clip(np.searchsorted(layout.node_x_m, x, side="right") - 1, 0, L.size - 1)
    xs = x - layout.node_x_m[sec]
    held, at = np.unique(sec, return_inverse=True)
    ends = np.stack([w[:, held], th[:, held], w[:, held + 1], th[:, held + 1]], -1)
    defl = sample_shapes(beta[:, held], L[held], ends, at, xs)
    if defl is None:
        coef = _section_coefficients(ends, beta[:, held], L[None, held])
        defl = _shape_at(coef[:, at, :], ends[:, at, :], beta[:, sec], L[sec], xs[None, :])

    # Scale: the largest translation (deck sample or vehicle Y) is +1.
    trans = np.concatenate([defl, veh[:, :, :3].reshape(nm, -1)], axis=1)
    peak = trans[np.arange(nm), np.argmax(np.abs(trans), axis=1)]
    peak = np.where(peak == 0.0, 1.0, peak)
    return defl / peak[:, None], veh / peak[:, None, None], fraction, problems
