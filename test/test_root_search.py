"""The compiled root search (isolation and polish in one kernel call) against the batched
reference path in spectrum.py on the numpy count, and the deck energy from end values against
quadrature of the exact shape."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from bridge_modal import solve
from bridge_modal.core.counting import CountingSystem
from bridge_modal.core.exact import lowest_frequency_scale
from bridge_modal.core.layout import build_layout
from bridge_modal.core.mode_shapes import (_section_coefficients, _shape_at,
                                           condensed_null_vectors, deck_kinetic_energy)
from bridge_modal.core.model import Bridge, Scenario
from bridge_modal.core.section import stiffness_derivatives, stiffness_functions
from bridge_modal.core.spectrum import find_roots
from bridge_modal.core.assembly import DynamicStiffness
from conftest import anchor_bridge, half_car
from test_kernels import dense_count
from test_anchors import sprung_mass

SCENARIOS = {
    "mixed": Scenario(Bridge((30.0, 40.0, 30.0), (1e11, 2e11, 1e11), (1e4, 1.2e4, 1e4)),
                      tuple(half_car(f"v{i}", x, wheelbase=w) for i, (x, w) in
                            enumerate([(3.0, 4.0), (21.5, 9.0), (44.0, 2.5), (70.2, 6.0)]))),
    # Identical trucks in a queue: clusters of close roots.
    "queue": Scenario(anchor_bridge(), tuple(half_car(f"t{i}", 5.0 + 9.0 * i)
                                             for i in range(9))),
}


def roots_both_ways(sc: Scenario, **request):
    cs = CountingSystem(build_layout(sc))
    poles = cs.vehicle_poles_rad_s
    common = dict(omega_scale=lowest_frequency_scale(cs.layout, poles),
                  avoid=poles if poles.size else None, **request)
    compiled = find_roots(cs.evaluate, isolate=cs.isolate, **common)
    reference = find_roots(cs.evaluate_numpy, **common)
    return cs, compiled, reference


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("request_", [{"n_modes": 24}, {"omega_max": 300.0}])
def test_the_compiled_search_finds_the_reference_roots(name, request_):
    cs, c, r = roots_both_ways(SCENARIOS[name], **request_)
    assert cs.isolate is not None
    assert c.verified and r.verified and not c.problems
    assert c.count_at_limit == c.omegas.size == r.omegas.size
    np.testing.assert_array_equal(c.multiplicity, r.multiplicity)
    np.testing.assert_allclose(c.omegas, r.omegas, rtol=1e-11)


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_compiled_root_is_where_the_reference_count_steps(name):
    # Independent of the polish: the numpy count just below and above each root.
    cs, c, _ = roots_both_ways(SCENARIOS[name], n_modes=24)
    distinct = np.unique(c.omegas)
    below = cs.evaluate_numpy(distinct * (1 - 3e-10)).count
    above = cs.evaluate_numpy(distinct * (1 + 3e-10)).count
    steps = np.array([np.count_nonzero(c.omegas == w) for w in distinct])
    np.testing.assert_array_equal(above - below, steps)
    np.testing.assert_array_equal(below, np.concatenate([[0], np.cumsum(steps)[:-1]]))


def test_equal_spans_match_the_closed_form_band():
    # Six equal spans: the band of the periodic beam in closed form. A bracket end can fall
    # on a root to round-off here (a pivot vanishes exactly). The numpy cyclic reduction is
    # no oracle on this deck: its equal odd blocks give exact zero pivots near the 4th root,
    # and its count is not monotone within 1e-10 of it.
    from test_completeness import periodic_band
    sc = Scenario(Bridge((30.0,) * 6, 1.0e11, 1.0e4))
    cs = CountingSystem(build_layout(sc))
    c = find_roots(cs.evaluate, n_modes=6, omega_scale=30.0, isolate=cs.isolate)
    exact = (periodic_band(6) / 30.0) ** 2 * math.sqrt(1e11 / 1e4)
    assert c.verified and not c.problems
    np.testing.assert_allclose(c.omegas, exact, rtol=1e-14)


def test_windows_are_searched_like_the_reference():
    sc = SCENARIOS["mixed"]
    wins = [(20.0, 60.0), (100.0, 180.0)]
    _, c, r = roots_both_ways(sc, windows=wins)
    assert c.verified and c.count_at_limit == c.omegas.size > 4
    np.testing.assert_allclose(c.omegas, r.omegas, rtol=1e-11)
    assert all(any(a < w < b for a, b in wins) for w in c.omegas)


def test_a_warm_start_finds_the_same_roots_in_fewer_evaluations():
    sc = SCENARIOS["queue"]
    cold = solve(sc, modes=20)
    moved = sc.with_vehicles([v.moved_to(v.x + 0.5) for v in sc.vehicles])
    warm = solve(moved, modes=20, warm_start=cold)
    again = solve(moved, modes=20)
    np.testing.assert_allclose(warm.omegas_rad_s, again.omegas_rad_s, rtol=1e-11)
    assert warm.evaluations < again.evaluations


def test_a_mode_below_zero_is_reported_at_zero_after_a_bounded_search():
    # The anchors' sprung mass has a body on a 1e-12 suspension: its rigid-ground stiffness is
    # singular to round-off and one ω² comes out negative, a mode below every ω > 0. Halving
    # towards 0 would never isolate it; it is reported at 0 with a note, the rest exact.
    mass, k = 0.2, 0.2 * math.pi ** 4
    r = solve(Scenario(Bridge((1.0,), 1.0, 1.0), (sprung_mass(0.5, mass, k),)),
              max_frequency_hz=30 * math.pi ** 2 / (2 * math.pi))
    assert r.omegas_rad_s[0] == 0.0 and r.count_verified
    assert any("ω = 0" in p for p in r.problems)
    assert r.evaluations < 400


# ---- the deck's kinetic energy from end values -----------------------------------------------
def test_stiffness_derivatives_tend_to_the_consistent_mass_matrix():
    # K ≈ K_static − ω² M_consistent for a short section: dF/dz → −(156, 22, 4, −54, −13, −3)/420.
    d = stiffness_derivatives(np.array([1e-4]))[0]
    np.testing.assert_allclose(d * 420, [-156, -22, -4, 54, 13, 3], rtol=1e-12)


@pytest.mark.parametrize("lam", [0.4, 1.2, 1.4999, 1.5, 2.3, 4.0, 7.0, 15.0, 40.0])
def test_stiffness_derivatives_match_differences_of_the_stiffness_functions(lam):
    h = 1e-5 * lam
    fp, fm = stiffness_functions(np.array([lam + h]))[0][0], stiffness_functions(
        np.array([lam - h]))[0][0]
    diff = (fp - fm) / (2 * h) / (4 * lam ** 3)           # dF/dz = dF/dλ / (4λ³)
    np.testing.assert_allclose(stiffness_derivatives(np.array([lam]))[0], diff, rtol=2e-6,
                               atol=1e-9 * np.max(np.abs(diff)))


@pytest.mark.parametrize("name", ["mixed", "queue"])
def test_deck_energy_from_end_values_equals_quadrature_of_the_shape(name):
    sc = SCENARIOS[name]
    lay = build_layout(sc)
    r = solve(sc, modes=12)
    cs = CountingSystem(lay)
    om = r.omegas_rad_s
    mult = np.array([m.multiplicity for m in r.modes])
    w, th, _, _ = condensed_null_vectors(cs, om, mult, np.random.default_rng(1))
    L, mpl = lay.section_length_m, lay.section_mass_per_length
    beta = np.sqrt(om)[:, None] * (mpl / lay.section_flexural_rigidity)[None, :] ** 0.25
    ends = np.stack([w[:, :-1], th[:, :-1], w[:, 1:], th[:, 1:]], -1)
    coef = _section_coefficients(ends, beta, L[None, :])
    gx, gw = np.polynomial.legendre.leggauss(48)
    xi = 0.5 * (gx[None, :] + 1.0) * L[:, None]
    phi = _shape_at(coef[..., None, :], ends[..., None, :], beta[..., None], L[None, :, None],
                    xi[None, :, :])
    quad = (phi ** 2 * gw).sum(-1) @ (0.5 * L * mpl)
    for dF in (cs.section_derivatives(om), stiffness_derivatives(beta * L)):
        np.testing.assert_allclose(deck_kinetic_energy(w, th, dF, L, mpl), quad, rtol=1e-9)


def test_the_kernel_section_derivatives_equal_numpy():
    cs = CountingSystem(build_layout(SCENARIOS["mixed"]))
    om = np.geomspace(0.5, 3000.0, 40)
    lam = (om[:, None] ** 0.5 * cs.layout.section_length_m
           * (cs.layout.section_mass_per_length / cs.layout.section_flexural_rigidity) ** 0.25)
    np.testing.assert_allclose(cs.section_derivatives(om), stiffness_derivatives(lam),
                               rtol=1e-12, atol=1e-300)


def test_the_kernel_samples_shapes_as_numpy_does():
    # Random end values on sections with βL from 1e-5 to 5e-4 (the Hermite branch) and from
    # 0.3 to 40. (In between, random end values are far from any smooth shape and the basis'
    # round-off, ~eps/(βL)³, is the difference; a mode's end values are consistent.)
    from bridge_modal.core.counting import sample_shapes
    rng = np.random.default_rng(3)
    nm, nh = 3, 40
    L = rng.uniform(0.05, 30.0, nh)
    lam = np.concatenate([np.geomspace(1e-5, 5e-4, 30), np.geomspace(0.3, 40.0, 90)])
    beta = rng.permutation(lam).reshape(nm, nh) / L
    ends = rng.standard_normal((nm, nh, 4))
    at = rng.integers(0, nh, 300)
    xs = rng.uniform(0.0, 1.0, at.size) * L[at]
    coef = _section_coefficients(ends, beta, L[None, :])
    ref = _shape_at(coef[:, at, :], ends[:, at, :], beta[:, at], L[at], xs[None, :])
    np.testing.assert_allclose(sample_shapes(beta, L, ends, at, xs), ref, rtol=1e-10, atol=1e-10)


@st.composite
def traffic_layouts(draw):
    """Up to four spans and up to eight vehicles anywhere (overlapping, next to supports)."""
    sp = draw(st.lists(st.floats(10.0, 40.0), min_size=1, max_size=4))
    bridge = Bridge(tuple(sp), 1e11, 1.2e4)
    vehicles = []
    for i in range(draw(st.integers(0, 8))):
        vehicles.append(half_car(f"v{i}", draw(st.floats(-6.0, sum(sp))),
                                 wheelbase=draw(st.floats(1.5, 9.0)),
                                 body_mass=draw(st.floats(1e3, 4e4))))
    return Scenario(bridge, tuple(vehicles))


#: Two identical half-cars side by side (two lanes), a wheel on the abutment: their difference
#: mode sits on their rigid-ground pitch frequency, where F is exactly zero though the count
#: does not step. Hypothesis found it: the kernel took that end of the lowest root's bracket for
#: the root and returned one frequency twice (and a mode short of the roots).
SIDE_BY_SIDE = dict(wheel_mass_1=1e3, wheel_mass_2=1e3, body_mass=1e3, body_pitch_inertia=1e5,
                    suspension_stiffness_1=1e6, suspension_stiffness_2=1e6,
                    tyre_stiffness_1=3.5e6, tyre_stiffness_2=3.5e6, wheelbase=2.0,
                    cg_fraction=0.5)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(traffic_layouts(), st.floats(-1.0, 1.0))
@example(Scenario(Bridge((10.0,), 1e11, 1.2e4), (half_car("v0", 0.0, **SIDE_BY_SIDE),
                                                 half_car("v1", 0.0, **SIDE_BY_SIDE))), 0.0)
def test_compiled_roots_step_the_reference_count_cold_and_warm(scenario, dx):
    # Every root, cold and warm-started from the layout moved by dx, sits where an
    # independent count steps by its multiplicity: the numpy cyclic reduction (another
    # elimination, no root loop) or the dense eigenvalues of the uncondensed matrix (no
    # condensation at all). Either alone can be off 3e-10 from a root: the cyclic reduction
    # on equal bare spans (exact zero pivots) or next to a 4 kHz root, the dense eigenvalues
    # next to a vehicle's own frequency. A misplaced root fails both.
    cold = solve(scenario, modes=12)
    moved = scenario.with_vehicles([v.moved_to(v.x + dx) for v in scenario.vehicles])
    for r in (cold, solve(moved, modes=12, warm_start=cold)):
        assert r.count_verified and r.count_at_limit == len(r.modes), r.problems
        lay = build_layout(scenario if r is cold else moved)
        om = np.unique(r.omegas_rad_s)
        om = om[om > 0]
        mult = np.array([np.count_nonzero(r.omegas_rad_s == w) for w in om])
        cs, ds = CountingSystem(lay), DynamicStiffness(lay)
        lo, hi = om * (1 - 3e-10), om * (1 + 3e-10)
        start = np.concatenate([[0], np.cumsum(mult)[:-1]]) + np.count_nonzero(
            r.omegas_rad_s == 0)
        by_numpy = (cs.evaluate_numpy(lo).count == start) & (
            cs.evaluate_numpy(hi).count == start + mult)
        by_dense = (dense_count(lay, ds, lo) == start) & (dense_count(lay, ds, hi) == start + mult)
        assert np.all(by_numpy | by_dense), (om[~(by_numpy | by_dense)], r.problems)


@pytest.mark.parametrize("name", ["mixed", "queue"])
def test_the_kernel_mode_vectors_equal_the_general_path(name):
    # Same roots, same random right-hand sides: the kernel's one-call path and the general
    # numpy path (which handles repeated roots and decoupled vehicles too) give one vector.
    sc = SCENARIOS[name]
    lay = build_layout(sc)
    r = solve(sc, modes=14)
    om = r.omegas_rad_s
    assert all(m.multiplicity == 1 for m in r.modes)
    cs = CountingSystem(lay)
    nn, nv = lay.n_nodes, len(lay.vehicles)
    V, notes = cs.mode_vectors(om, np.random.default_rng(4).standard_normal((om.size,
                                                                             cs.n_unknowns)))
    fast = (V[:, :nn], V[:, nn:2 * nn], V[:, 2 * nn:].reshape(om.size, nv, 4), notes)
    slow = condensed_null_vectors(cs, om, np.ones(om.size, int), np.random.default_rng(4))
    for a, b in zip(fast[:3], slow[:3]):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    assert fast[3] == slow[3]           # a root on an exactly singular point: the same note


MODE_SET_CASES = dict(SCENARIOS, **{
    # A wheel 2 mm from a support (a short section, Hermite sampling there) and a vehicle
    # with one wheel off the deck.
    "short and off": Scenario(anchor_bridge(), (half_car("s", 19.998), half_car("o", -2.0),
                                                half_car("m", 12.0))),
    "bare": Scenario(anchor_bridge()),
})


@pytest.mark.parametrize("name", MODE_SET_CASES)
def test_the_kernel_mode_set_equals_the_uncondensed_solution(name):
    # The one-call modes (vectors, energies, samples, scale) against null vectors of the
    # uncondensed banded system, energies and samples by numpy: independent paths.
    from bridge_modal.core.mode_shapes import _general_modes, start_vectors
    sc = MODE_SET_CASES[name]
    lay = build_layout(sc)
    cs = CountingSystem(lay)
    r = solve(sc, modes=12)
    om = r.omegas_rad_s
    assert all(m.multiplicity == 1 for m in r.modes)
    x = np.linspace(0.0, lay.node_x_m[-1], 157)
    got = cs.mode_set(om, start_vectors(om.size * cs.n_unknowns).reshape(om.size, -1), x)
    assert got is not None
    defl, veh, frac, _ = got
    d0, v0, f0, _ = _general_modes(lay, None, om, np.ones(om.size, int), x)
    # On a symmetric deck a mode's largest translation is reached twice, ±: which one is +1
    # is round-off. Match the sign, then check the scale on its own below.
    flip = np.where(np.einsum("ks,ks->k", defl, d0) < 0, -1.0, 1.0)
    d0, v0 = d0 * flip[:, None], v0 * flip[:, None, None]
    assert defl.shape == (12, 157) and veh.shape == (12, len(lay.vehicles), 4)
    np.testing.assert_allclose(defl, d0, atol=1e-7)
    np.testing.assert_allclose(veh, v0, atol=1e-7)
    np.testing.assert_allclose(frac, f0, rtol=1e-8)
    # The scale: the largest translation is +1 in every mode.
    trans = np.concatenate([defl, veh[:, :, :3].reshape(om.size, -1)], axis=1)
    np.testing.assert_allclose(trans.max(axis=1), 1.0, rtol=1e-12)
    assert np.all(np.abs(trans).max(axis=1) <= 1.0 + 1e-12)


def test_the_kernel_mode_set_refuses_points_out_of_order():
    cs = CountingSystem(build_layout(SCENARIOS["mixed"]))
    om = solve(SCENARIOS["mixed"], modes=2).omegas_rad_s
    with pytest.raises(RuntimeError, match=r"sample points not in ascending order \(rc -3\)"):
        cs.mode_set(om, np.ones((2, cs.n_unknowns)), np.array([0.0, 5.0, 4.0]))


def test_start_vectors_are_the_seeded_stream():
    from bridge_modal.core.mode_shapes import START_SEED, start_vectors
    for n in (7, 5000, 9000):
        np.testing.assert_array_equal(start_vectors(n),
                                      np.random.default_rng(START_SEED).standard_normal(n))


def test_a_root_on_an_exactly_singular_point_is_solved_beside_it():
    # The polish can land on an ω where a pivot is exactly 0 (F = 0, sign 0): no solve exists
    # there. The kernel solves at ω·(1 + 1e-13) and says so, as the banded path does.
    from bridge_modal.core.mode_shapes import _general_modes, start_vectors
    sc = MODE_SET_CASES["bare"]
    lay = build_layout(sc)
    cs = CountingSystem(lay)
    om = solve(sc, modes=12).omegas_rad_s
    near = om[11] + np.arange(-3000, 3001) * np.spacing(om[11])
    zero = near[cs.evaluate(near).sign_f == 0]
    assert zero.size                    # the count meets an exactly zero pivot by this root
    om[11] = zero[0]
    x = np.linspace(0.0, 100.0, 51)
    got = cs.mode_set(om, start_vectors(om.size * cs.n_unknowns).reshape(om.size, -1), x)
    assert got is not None and np.all(np.isfinite(got[0]))
    assert got[3] == [f"K(ω) exactly singular at ω = {zero[0]:.12g} rad/s; "
                      "solved at ω·(1 + 1e-13)"]
    d0 = _general_modes(lay, None, om, np.ones(om.size, int), x)[0]
    flip = np.where(np.einsum("ks,ks->k", got[0], d0) < 0, -1.0, 1.0)
    np.testing.assert_allclose(got[0], d0 * flip[:, None], atol=1e-7)
