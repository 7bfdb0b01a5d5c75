"""The validation anchors (shared/reference/validation-anchors.md), each from outside our code."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_modal import solve
from bridge_modal.core.model import Bridge, Scenario, Vehicle
from bridge_modal.core.vehicle import rigid_ground_frequencies
from conftest import anchor_bridge, half_car

# --- 1. bare continuous beams, ω = (λ/L)² sqrt(EI/m) -------------------------------------
TWO_SPANS = [3.14159265, 3.92660231, 6.28318531, 7.06858275, 9.42477796, 10.21017612]
THREE_SPANS = [3.14159265, 3.55640846, 4.29752969, 6.28318531, 6.70759565, 7.42954133,
               9.42477796, 9.84879257, 10.57156091]


@pytest.mark.parametrize("n_spans, lambdas", [(2, TWO_SPANS), (3, THREE_SPANS)])
def test_bare_equal_spans(n_spans, lambdas):
    L, EI, m = 17.0, 3.2e10, 1.1e4
    r = solve(Scenario(Bridge((L,) * n_spans, EI, m)), modes=len(lambdas))
    lam = L * (r.omegas_rad_s ** 2 * m / EI) ** 0.25
    np.testing.assert_allclose(lam, lambdas, rtol=2e-9)
    assert r.count_verified
    assert all(mode.kind == "bridge" and mode.bridge_energy_fraction == 1.0 for mode in r.modes)


def test_antisymmetric_modes_are_exact_multiples_of_pi():
    # The n-th antisymmetric mode of two equal spans is the simply supported span mode, nπ.
    r = solve(Scenario(Bridge((1.0, 1.0), 1.0, 1.0)), modes=6)
    lam = np.sqrt(r.omegas_rad_s)
    np.testing.assert_allclose(lam[[0, 2, 4]], [math.pi, 2 * math.pi, 3 * math.pi], rtol=1e-12)


# --- 2. a single sprung mass (one DOF) ----------------------------------------------------
def sprung_mass(x: float, mass: float, stiffness: float) -> Vehicle:
    """A half-car reduced to one sprung mass on a spring at ``x``.

    Wheel 1 is the sprung mass (m_t1 = M on the tyre spring k). Its suspension is 1e-12 of k,
    so the body and wheel 2 (off the deck, on rigid ground) are decoupled to 1e-12; they add
    roots near 1e-5 rad/s and near 1e6 rad/s, far from the anchors, which are filtered out."""
    return Vehicle(id="M", x=x, wheel_mass_1=mass, wheel_mass_2=1e-6, body_mass=1.0,
                   body_pitch_inertia=1.0, suspension_stiffness_1=1e-12 * stiffness,
                   suspension_stiffness_2=1e-12 * stiffness, tyre_stiffness_1=stiffness,
                   tyre_stiffness_2=1e6, wheelbase=10.0, cg_fraction=0.5)


SPRUNG_CASES = [
    ((1.0,), 0.5, 0.2, 1.0, [0.73182572, 1.36239206, 4.0, 9.0225604, 16.0, 25.00801969]),
    ((1.0,), 0.5, 0.2, 4.0, [0.83910933, 4.0, 4.50372725, 9.45319683, 16.0, 25.13316357]),
    ((1.0, 1.0), 0.5, 0.4, 1.0, [0.70369277, 1.22638198, 1.79879015, 4.0, 5.06933003,
                                 9.02242848]),
]


@pytest.mark.parametrize("spans, x, mass, ratio, expected", SPRUNG_CASES)
def test_single_sprung_mass(spans, x, mass, ratio, expected):
    # sqrt(k/M) = ratio·π²
    k = mass * (ratio * math.pi ** 2) ** 2
    r = solve(Scenario(Bridge(spans, 1.0, 1.0), (sprung_mass(x, mass, k),)),
              max_frequency_hz=30 * math.pi ** 2 / (2 * math.pi))
    w = r.omegas_rad_s / math.pi ** 2
    w = w[(w > 0.1) & (w < 26.0)][:len(expected)]
    np.testing.assert_allclose(w, expected, rtol=2e-8)
    assert r.count_verified


def test_mass_on_a_modal_node_is_found():
    # Exactly 4π²: the second span mode has a node where the mass sits, so a determinant sign
    # scan sees no change there; the count still finds it.
    k = 0.2 * math.pi ** 4
    r = solve(Scenario(Bridge((1.0,), 1.0, 1.0), (sprung_mass(0.5, 0.2, k),)),
              max_frequency_hz=5 * math.pi ** 2 / (2 * math.pi))
    w = r.omegas_rad_s / math.pi ** 2
    assert np.any(np.abs(w - 4.0) < 1e-10)


# --- 3. the three-span bridge with half-cars (Hz) ---------------------------------------------
BARE = [4.112499, 6.731739, 8.075723, 15.476293, 23.634905, 25.764944, 33.894389, 49.672941]
PLUS_A = [1.395537, 1.564229, 4.114603, 6.721428, 8.055873, 10.706630, 10.772873, 15.478875,
          23.638294, 25.768759, 33.895605, 49.674793]
PLUS_AB = [1.391021, 1.396752, 1.564181, 1.564231, 4.124688, 6.721318, 8.042722, 10.704001,
           10.706792, 10.743032, 10.781579, 15.486161, 23.641450, 25.769595, 33.902340,
           49.676645]


@pytest.mark.parametrize("vehicles, expected", [
    ((), BARE),
    ((("A", 12.5),), PLUS_A),
    ((("A", 12.5), ("B", 47.5)), PLUS_AB),
])
@pytest.mark.parametrize("method", ["exact", "fe"])
def test_three_span_half_cars(vehicles, expected, method):
    sc = Scenario(anchor_bridge(), tuple(half_car(i, x) for i, x in vehicles))
    kwargs = {"max_element_length_m": 0.25} if method == "fe" else {}
    r = solve(sc, modes=len(expected), method=method, **kwargs)
    # The anchors are printed to 6 decimals: half a unit of the last place; FE at 0.25 m
    # elements is itself within 1e-7 (h⁴ convergence).
    rtol = 1e-7 if method == "fe" else 0.0
    np.testing.assert_allclose(r.frequencies_hz, expected, rtol=rtol, atol=5.01e-7)
    assert r.count_verified


def test_close_pair_is_resolved(scenario_ab):
    r = solve(scenario_ab, modes=4)
    f = r.frequencies_hz
    assert f[3] - f[2] == pytest.approx(1.564231 - 1.564181, abs=2e-6)
    assert r.count_verified and r.count_at_limit == 4


# --- 4. vehicle on rigid ground (Table 4), rad/s -------------------------------------------------
def paper_vehicle(body_mass, pitch, k):
    return Vehicle(id="v", x=0.0, wheel_mass_1=1500.0, wheel_mass_2=1500.0, body_mass=body_mass,
                   body_pitch_inertia=pitch, suspension_stiffness_1=k, suspension_stiffness_2=k,
                   tyre_stiffness_1=k, tyre_stiffness_2=k, wheelbase=4.0, cg_fraction=0.5)


@pytest.mark.parametrize("body_mass, pitch, k, expected", [
    (2.77e4, 1.67e5, 2.4e7, [23.760, 29.034, 180.514, 181.356]),
    (2.77e4, 1.67e5, 3.55e7, [28.897, 35.312, 219.542, 220.567]),
    (1.77e4, 1.47e5, 2.4e7, [25.293, 36.036, 180.738, 182.793]),
])
def test_vehicle_on_rigid_ground(body_mass, pitch, k, expected):
    np.testing.assert_allclose(rigid_ground_frequencies(paper_vehicle(body_mass, pitch, k)),
                               expected, rtol=0, atol=5.01e-4)


# --- 5. the paper's bridges ------------------------------------------------------------------------
def test_paper_two_span_bare_frequency():
    c = 48.83 / (math.pi / 20.0) ** 2          # sqrt(EI/m) that ERRATA.md infers
    r = solve(Scenario(Bridge((20.0, 20.0), 2.0e4 * c ** 2, 2.0e4)), modes=1)
    assert r.omegas_rad_s[0] == pytest.approx(48.83, rel=1e-12)


def test_paper_three_span_ratios():
    # Table 2, no vehicles: 26.77 / 39.24 / 49.36 rad/s with 25 + 30 + 25 m (ERRATA.md).
    r = solve(Scenario(Bridge((25.0, 30.0, 25.0), 1.0, 1.0)), modes=3)
    w = r.omegas_rad_s
    np.testing.assert_allclose(w[1:] / w[0], [39.24 / 26.77, 49.36 / 26.77], rtol=4e-4)
