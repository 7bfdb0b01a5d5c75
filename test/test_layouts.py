"""Layouts the paper is silent on, each checked against the independent FE solver."""

from __future__ import annotations

import numpy as np
import pytest

from bridge_modal import solve
from bridge_modal.core.model import Scenario
from conftest import anchor_bridge, half_car

H = 0.25   # FE element length, m: 1e-7 relative on these modes


def check_against_fe(sc: Scenario, modes: int = 14, rtol: float = 3e-7):
    ex = solve(sc, modes=modes)
    fe = solve(sc, modes=modes, method="fe", max_element_length_m=H)
    assert ex.count_verified, ex.problems
    assert fe.count_verified
    np.testing.assert_allclose(ex.omegas_rad_s, fe.omegas_rad_s, rtol=rtol)
    # FE is a Rayleigh–Ritz upper bound.
    assert np.all(fe.omegas_rad_s >= ex.omegas_rad_s * (1 - 1e-9))
    return ex


def test_support_between_the_wheels():
    # Appendix A: support at 30 m between wheels at 28 and 33 m.
    ex = check_against_fe(Scenario(anchor_bridge(), (half_car("A", 28.0),)))
    assert ex.vehicles_on_deck == ("A",)


@pytest.mark.parametrize("x", [30.0, 0.0, 100.0 - 5.0])
def test_wheel_exactly_over_a_support_or_abutment(x):
    ex = check_against_fe(Scenario(anchor_bridge(), (half_car("A", x),)))
    assert ex.wheels_on_ground


def test_bumper_to_bumper():
    # Wheel 2 of A and wheel 1 of B at the same x.
    check_against_fe(Scenario(anchor_bridge(), (half_car("A", 40.0), half_car("B", 45.0))))


def test_overlapping_vehicles_in_two_lanes():
    check_against_fe(Scenario(anchor_bridge(), (half_car("A", 40.0), half_car("B", 42.0),
                                                half_car("C", 43.0, wheelbase=8.0))))


def test_wheel_off_the_deck_rests_on_rigid_ground():
    ex = check_against_fe(Scenario(anchor_bridge(), (half_car("A", -2.0),
                                                     half_car("B", 97.5))))
    assert set(ex.wheels_on_ground) == {"A:1", "B:2"}


def test_vehicle_wholly_off_the_deck_is_left_out():
    bare = solve(Scenario(anchor_bridge()), modes=8)
    r = solve(Scenario(anchor_bridge(), (half_car("gone", 130.0), half_car("early", -20.0))),
              modes=8)
    assert r.vehicles_left_out == {"gone": "no wheel on the deck", "early": "no wheel on the deck"}
    assert r.vehicles_on_deck == ()
    np.testing.assert_allclose(r.omegas_rad_s, bare.omegas_rad_s, rtol=1e-13)


def test_close_wheels_are_exact_at_every_gap():
    # A section δ long has stiffness ~(30 m / δ)³ larger than its neighbours; in node unknowns
    # its rigid-body motion would be a difference of huge numbers. Oracle: a cubic fit of the
    # frequencies against the gap through gaps 0, 5, 10 and 15 cm (smooth in the gap); FE is
    # no help here, as a millimetre element ruins FE itself.
    def freqs(gap):
        sc = Scenario(anchor_bridge(), (half_car("A", 40.0), half_car("B", 45.0 + gap)))
        r = solve(sc, modes=14)
        assert r.count_verified, (gap, r.problems)
        return r.omegas_rad_s
    g = np.array([0.0, 0.05, 0.10, 0.15])
    F = np.array([freqs(x) for x in g])
    for gap in (2e-2, 5e-3, 1e-3, 1e-4, 1e-6):
        fit = np.array([np.polyval(np.polyfit(g, F[:, k], 3), gap) for k in range(F.shape[1])])
        np.testing.assert_allclose(freqs(gap), fit, rtol=2e-11)
    check_against_fe(Scenario(anchor_bridge(), (half_car("A", 40.0), half_car("B", 45.1))))


def test_wheel_next_to_a_support():
    check_against_fe(Scenario(anchor_bridge(), (half_car("A", 29.9),)))


def test_per_span_properties():
    from bridge_modal.core.model import Bridge
    br = Bridge((30.0, 40.0, 30.0), (1.0e11, 2.0e11, 0.8e11), (1.0e4, 1.3e4, 0.9e4))
    check_against_fe(Scenario(br, (half_car("A", 12.5), half_car("B", 47.5))))


def test_energy_fractions_are_fractions(scenario_ab):
    r = solve(scenario_ab, modes=16)
    fr = np.array([m.bridge_energy_fraction for m in r.modes])
    assert np.all((fr >= 0) & (fr <= 1))
    fe = solve(scenario_ab, modes=16, method="fe", max_element_length_m=H)
    fr_fe = np.array([m.bridge_energy_fraction for m in fe.modes])
    np.testing.assert_allclose(fr, fr_fe, atol=2e-3)
    assert [m.kind for m in r.modes] == [m.kind for m in fe.modes]


def test_bare_single_span_shape_is_a_sine():
    from bridge_modal.core.model import Bridge
    r = solve(Scenario(Bridge((10.0,), 1.0e9, 1.0e3)), modes=2, n_samples=101)
    m1, m2 = r.modes
    x = m1.x_m
    np.testing.assert_allclose(m1.deflection, np.sin(np.pi * x / 10.0), atol=1e-9)
    np.testing.assert_allclose(np.abs(m2.deflection), np.abs(np.sin(2 * np.pi * x / 10.0)),
                               atol=1e-9)


def test_vehicle_touching_only_an_abutment_is_decoupled_with_its_own_modes():
    """Wheel 2 exactly on the left abutment, wheel 1 on the approach: the vehicle rests on
    rigid ground only, so its modes are its own (Table 4, anchors section 4) and the deck
    stays still in them; the bridge keeps its bare first frequency."""
    from bridge_modal import Bridge, Scenario, solve
    from bridge_modal.core.model import Vehicle
    truck = Vehicle(id="t", x=-4.0, wheel_mass_1=1500.0, wheel_mass_2=1500.0, body_mass=2.77e4,
                    body_pitch_inertia=1.67e5, suspension_stiffness_1=2.4e7,
                    suspension_stiffness_2=2.4e7, tyre_stiffness_1=2.4e7,
                    tyre_stiffness_2=2.4e7, wheelbase=4.0, cg_fraction=0.5)
    bridge = Bridge((20.0, 20.0), 7.8329e10, 2.0e4)
    r = solve(Scenario(bridge, (truck,)), modes=3)
    own = r.modes[:2]
    assert [m.omega_rad_s for m in own] == pytest.approx([23.760, 29.034], abs=6e-4)
    for m in own:
        assert m.bridge_energy_fraction == 0.0 and np.max(np.abs(m.deflection)) == 0.0
        assert np.max(np.abs(m.vehicle_dofs)) == pytest.approx(1.0)
    assert r.modes[2].omega_rad_s == pytest.approx(
        solve(Scenario(bridge), modes=1).omegas_rad_s[0], rel=1e-12)
    assert r.modes[2].bridge_energy_fraction == 1.0


def _car_jam(n: int) -> Scenario:
    from bridge_modal.core.model import Bridge, Vehicle
    from bridge_modal.io.scenario import load_vehicle_classes
    from conftest import ROOT
    car = load_vehicle_classes(ROOT / "config" / "vehicle_classes.yaml")["car"]
    b = Bridge((25.0, 30.0, 25.0), 7.9586e10, 2.0e4)
    xs = np.linspace(0.3, b.length_m - car["wheelbase"] - 0.3, n)
    return Scenario(b, tuple(Vehicle(id=f"c{i}", x=float(x), **car) for i, x in enumerate(xs)))


def test_a_jam_of_100_cars_is_solved_by_the_node_like_any_layout():
    # Every car's wheels straddle two or three others': these once chained into one dense
    # elimination group (1 GiB, MemoryError in the node). The node's predictor solves it, and
    # its tracked bridge frequencies equal the independent FE's, tracked the same way.
    from bridge_modal.core.counting import CountingSystem
    from bridge_modal.core.layout import build_layout
    from bridge_modal.core.tracking import track
    from bridge_modal.monitoring import Predictor
    sc = _car_jam(100)
    assert CountingSystem(build_layout(sc)).max_group_size <= 16
    predictor = Predictor(sc.bridge, 3)
    predicted, result = predictor.predict(sc)
    assert result.count_verified and len(result.vehicles_on_deck) == 100
    bare = solve(Scenario(sc.bridge), modes=3, n_samples=Predictor.SAMPLES)
    fe = solve(sc, max_frequency_hz=bare.frequencies_hz[-1] * 1.3, method="fe",
               max_element_length_m=H, n_samples=Predictor.SAMPLES)
    assert fe.count_verified
    np.testing.assert_allclose(predicted, np.sort(track(sc.bridge, bare.modes,
                                                        fe.modes).frequencies_hz), rtol=1e-7)
