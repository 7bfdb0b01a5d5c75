"""Window solves: every root inside given intervals, each window proved by the count."""

from __future__ import annotations

import numpy as np
import pytest

from bridge_modal import BridgeModalError, solve
from bridge_modal.core.model import Scenario
from bridge_modal.monitoring import Predictor
from conftest import anchor_bridge, half_car

WINDOWS = [(1.5, 1.6), (6.0, 9.0), (10.7, 10.8)]


def inside(f, windows):
    return np.array([x for x in f if any(a < x < b for a, b in windows)])


def test_window_roots_equal_the_full_spectrum(scenario_ab):
    full = solve(scenario_ab, max_frequency_hz=20.0).frequencies_hz
    r = solve(scenario_ab, windows_hz=WINDOWS)
    assert r.count_verified and r.count_at_limit == len(r.modes)
    np.testing.assert_allclose(r.frequencies_hz, inside(full, WINDOWS), rtol=1e-12)
    # The close pair 1.564181 / 1.564231 Hz is inside the first window.
    assert len(inside(r.frequencies_hz, [(1.5, 1.6)])) == 2


def test_warm_window_solve(scenario_ab):
    first = solve(scenario_ab, windows_hz=WINDOWS)
    moved = Scenario(anchor_bridge(), (half_car("A", 13.0), half_car("B", 47.0)))
    warm = solve(moved, windows_hz=WINDOWS, warm_start=first)
    full = solve(moved, max_frequency_hz=20.0).frequencies_hz
    assert warm.count_verified
    np.testing.assert_allclose(warm.frequencies_hz, inside(full, WINDOWS), rtol=1e-12)


@pytest.mark.parametrize("kwargs, needle", [
    (dict(windows_hz=[(2.0, 1.0)]), "expected intervals 0 < lo < hi"),
    (dict(windows_hz=[(1.0, 2.0)], modes=3), "only with method='exact' and without modes"),
])
def test_window_request_errors(scenario_ab, kwargs, needle):
    with pytest.raises(BridgeModalError, match=needle):
        solve(scenario_ab, **kwargs)


def test_predictor_matches_the_full_spectrum():
    # Windows around the bare frequencies give the same lowest bridge modes as a full solve,
    # including when a neighbouring bare mode moves into a window.
    p = Predictor(anchor_bridge(), modes=6)
    for vs in [(), (half_car("A", 12.5),), (half_car("A", 40.0), half_car("B", 45.0),
                                            half_car("C", 80.0, body_mass=4.0e4))]:
        sc = Scenario(anchor_bridge(), vs)
        got, _ = p.predict(sc)
        full = solve(sc, max_frequency_hz=60.0).bridge_frequencies_hz[:6]
        np.testing.assert_allclose(got, full, rtol=1e-11)


def test_predictor_fallback_when_a_window_misses_its_mode():
    # Windows of ±0.01 % cannot hold the loaded modes: the band-wide window takes over.
    p = Predictor(anchor_bridge(), modes=4, window=1e-4)
    sc = Scenario(anchor_bridge(), (half_car("A", 12.5), half_car("B", 47.5)))
    got, result = p.predict(sc)
    full = solve(sc, max_frequency_hz=60.0).bridge_frequencies_hz[:4]
    np.testing.assert_allclose(got, full, rtol=1e-11)
    assert result.count_verified
