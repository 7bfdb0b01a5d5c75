"""Mode tracking by shape: bare modes map to themselves; light traffic maps to the
bridge-dominated modes; a bridge mode that heavy trucks split into several coupled modes is
still found and the later modes keep their places."""

from __future__ import annotations

import numpy as np
import pytest

from bridge_modal import solve
from bridge_modal.core.model import Bridge, Scenario, Vehicle
from bridge_modal.core.tracking import deck_mass_weights, track
from bridge_modal.io.bag import read_bag
from bridge_modal.workflows.node_config import load_monitor_settings
from bridge_modal.monitoring import Predictor, TrafficState
from conftest import ROOT

BRIDGE = Bridge((25.0, 30.0, 25.0), 7.9586e10, 2.0e4)


def test_bare_modes_map_to_themselves():
    bare = solve(Scenario(BRIDGE), modes=6, n_samples=81).modes
    t = track(BRIDGE, bare, bare)
    assert t.indices.tolist() == list(range(6))
    assert np.allclose(t.scores, 1.0, atol=1e-6)


def test_mass_weights_integrate_the_deck_mass():
    b = Bridge((10.0, 20.0), 1e10, (1e3, 3e3))
    w = deck_mass_weights(b, np.linspace(0, 30, 301))
    assert w.sum() == pytest.approx(10 * 1e3 + 20 * 3e3, rel=1e-2)


def test_light_traffic_maps_to_the_bridge_dominated_modes():
    cars = [Vehicle(id=f"c{i}", x=x, **load_monitor_settings(
        ROOT / "config" / "three_span_paper.yaml").classes["car"])
        for i, x in enumerate((5.0, 31.0, 66.0))]
    bare = solve(Scenario(BRIDGE), modes=5, n_samples=81).modes
    loaded = solve(Scenario(BRIDGE, tuple(cars)), max_frequency_hz=30.0, n_samples=81)
    t = track(BRIDGE, bare, loaded.modes)
    assert t.complete and np.all(t.scores > 0.9)
    assert np.allclose(t.frequencies_hz, loaded.bridge_frequencies_hz[:5], rtol=1e-12)


@pytest.fixture(scope="module")
def heavy_layout() -> Scenario:
    """Six vehicles, three of them trucks, from bag 2 at 34.1 s: the first bridge mode splits."""
    settings = load_monitor_settings(ROOT / "config" / "three_span_paper.yaml")
    traffic = TrafficState(settings.bridge, settings.classes, settings.default_vehicle_class)
    for m in read_bag(ROOT / "bags" / "2_mixed_three_span.mcap"):
        if m.topic.endswith("vehicle_parameters"):
            for st in m.message.status:
                traffic.update_parameters(st.name, {kv.key: kv.value for kv in st.values})
        elif m.topic.endswith("vehicle_positions") and \
                m.log_time_ns - 1_780_300_800 * 10**9 == 34_100_000_000:
            return traffic.scenario(list(m.message.name), list(m.message.position))
    raise AssertionError("layout not found")


def test_a_split_bridge_mode_is_still_found(heavy_layout):
    bare = solve(Scenario(BRIDGE), modes=5, n_samples=81)
    loaded = solve(heavy_layout, max_frequency_hz=30.0, n_samples=81)
    assert len(heavy_layout.vehicles) == 6
    # The energy rule loses the first bridge mode here: fewer bridge-dominated modes below
    # the second bare frequency than the bare bridge has.
    assert np.count_nonzero(loaded.bridge_frequencies_hz < bare.frequencies_hz[1] * 0.97) == 0
    t = track(BRIDGE, bare.modes, loaded.modes)
    assert t.complete
    f = t.frequencies_hz
    assert 3.5 < f[0] < 5.2 and loaded.modes[t.indices[0]].bridge_energy_fraction < 0.5
    assert np.allclose(f[1:], bare.frequencies_hz[1:], rtol=0.03)   # later modes keep places
    # What the node publishes is the same, from its windowed solve.
    got, _ = Predictor(BRIDGE, 5).predict(heavy_layout)
    assert np.allclose(got, np.sort(f), rtol=1e-9)


def test_an_empty_deck_is_the_bare_bridge_exactly():
    # No traffic shift where 0 is meant: nobody on the deck, or a vehicle still off it, is
    # the bare bridge (its frequencies, not another solve's 1e-14 away); the vehicle off the
    # deck is named as left out.
    from bridge_modal.core.indices import viinf_percent
    from conftest import half_car
    p = Predictor(BRIDGE, 5)
    got, _ = p.predict(Scenario(BRIDGE, ()))
    assert got == p.bare_hz
    got, res = p.predict(Scenario(BRIDGE, (half_car("late", -40.0),)))
    assert got == p.bare_hz and "late" in res.vehicles_left_out
    assert [viinf_percent(a, b) for a, b in zip(got, p.bare_hz)] == [0.0] * 5
    loaded, _ = p.predict(Scenario(BRIDGE, (half_car("on", 20.0),)))
    assert all(a != b for a, b in zip(loaded, p.bare_hz))
