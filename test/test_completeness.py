"""Clustered and repeated spectra: the count must prove every root, none lost, none doubled."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from bridge_modal import solve
from bridge_modal.core.model import Bridge, Scenario
from conftest import half_car


def periodic_band(n_spans: int) -> np.ndarray:
    """λ of the first frequency band of n equal pinned spans, in closed form: the propagation
    constant μ = kπ/n of the periodic beam (Miles) satisfies
    cos μ = (sinh λ cos λ − cosh λ sin λ)/(sinh λ − sin λ); k = n gives λ = π."""
    def g(lam, mu):
        return ((math.sinh(lam) * math.cos(lam) - math.cosh(lam) * math.sin(lam))
                / (math.sinh(lam) - math.sin(lam)) - math.cos(mu))
    lams = [brentq(g, math.pi + 1e-12, 4.73, args=(k * math.pi / n_spans,), xtol=1e-15)
            for k in range(1, n_spans)]
    return np.sort(np.array(lams + [math.pi]))


def test_ten_equal_spans_band_is_complete():
    L = 30.0
    r = solve(Scenario(Bridge((L,) * 10, 1.0e11, 1.0e4)), modes=10)
    lam = L * (r.omegas_rad_s ** 2 * 1.0e4 / 1.0e11) ** 0.25
    np.testing.assert_allclose(lam, periodic_band(10), rtol=1e-10)
    assert r.count_verified and r.count_at_limit == 10


def test_ten_equal_spans_two_bands():
    # 20 roots: the first band (10 in [π, 4.73)) and the second (10 in [2π, 7.85)).
    r = solve(Scenario(Bridge((1.0,) * 10, 1.0, 1.0)), modes=20)
    lam = np.sqrt(r.omegas_rad_s)
    assert np.all((lam[:10] >= math.pi - 1e-9) & (lam[:10] < 4.7300407449))
    assert np.all((lam[10:] >= 2 * math.pi - 1e-9) & (lam[10:] < 7.8532046241))
    assert r.count_verified


def test_ten_equal_spans_with_vehicles_matches_fe():
    br = Bridge((20.0,) * 10, 1.0e11, 1.0e4)
    vs = tuple(half_car(f"v{i}", 7.5 + 20.0 * i) for i in range(0, 10, 3))
    sc = Scenario(br, vs)
    ex = solve(sc, modes=24)
    fe = solve(sc, modes=24, method="fe", max_element_length_m=0.5)
    assert ex.count_verified and fe.count_verified
    np.testing.assert_allclose(ex.omegas_rad_s, fe.omegas_rad_s, rtol=2e-6)


def test_identical_vehicles_placed_symmetrically():
    # Mirror-symmetric layout on a symmetric bridge: pairs of nearly equal vehicle modes.
    br = Bridge((30.0, 40.0, 30.0), 1.0e11, 1.0e4)
    vs = (half_car("L", 12.5), half_car("R", 100.0 - 12.5 - 5.0))
    ex = solve(Scenario(br, vs), modes=16)
    fe = solve(Scenario(br, vs), modes=16, method="fe", max_element_length_m=0.25)
    assert ex.count_verified
    np.testing.assert_allclose(ex.omegas_rad_s, fe.omegas_rad_s, rtol=2e-7)
    gaps = np.diff(ex.frequencies_hz)
    assert gaps.min() < 1e-3          # the pairs really are close


def test_decoupled_identical_vehicles_give_a_double_root():
    # Two identical vehicles each with both wheels over supports are decoupled from the deck:
    # their rigid-ground frequencies appear twice, exactly.
    br = Bridge((5.0, 5.0, 5.0, 5.0), 1.0e11, 1.0e4)
    vs = (half_car("a", 0.0, wheelbase=5.0), half_car("b", 10.0, wheelbase=10.0))
    vs = (half_car("a", 0.0, wheelbase=5.0), half_car("b", 10.0, wheelbase=5.0))
    r = solve(Scenario(br, vs), max_frequency_hz=12.0)
    assert r.count_verified
    f = r.frequencies_hz
    double = [m for m in r.modes if m.multiplicity == 2]
    assert len(double) == 8                      # four vehicle frequencies, each twice
    from bridge_modal.core.vehicle import rigid_ground_frequencies
    expected = np.repeat(rigid_ground_frequencies(vs[0]) / (2 * math.pi), 2)
    np.testing.assert_allclose(sorted(m.frequency_hz for m in double), expected, rtol=1e-10)
    assert f.size == r.count_at_limit


def test_many_modes_of_a_long_bridge_do_not_overflow():
    # βx reaches thousands along the deck: no overflow in local, scaled coordinates.
    L = 50.0
    r = solve(Scenario(Bridge((L,) * 4, 1.0e10, 2.0e4)), modes=120)
    assert r.count_verified
    lam = L * (r.omegas_rad_s ** 2 * 2.0e4 / 1.0e10) ** 0.25
    # Every band has exactly 4 roots, band k in [kπ, (k+1/2)π + small).
    bands = np.floor(lam / math.pi + 1e-9).astype(int)
    assert np.all(np.bincount(bands)[1:] == 4)
