"""Warm re-solves give the cold answer; the count still guards completeness."""

from __future__ import annotations

import numpy as np

from bridge_modal import ModalSolver, solve
from bridge_modal.core.model import Bridge, Scenario
from conftest import anchor_bridge, half_car


def ten_vehicles(shift: float = 0.0):
    return tuple(half_car(f"v{i}", 2.0 + 9.0 * i + shift, wheelbase=4.0) for i in range(10))


def test_warm_equals_cold_after_a_small_move():
    br = Bridge((25.0, 30.0, 25.0), 1.0e11, 1.0e4)
    first = solve(Scenario(br, ten_vehicles()), modes=20)
    moved = Scenario(br, ten_vehicles(0.5))
    warm = solve(moved, modes=20, warm_start=first)
    cold = solve(moved, modes=20)
    assert warm.warm_started and not cold.warm_started
    assert warm.count_verified
    np.testing.assert_allclose(warm.omegas_rad_s, cold.omegas_rad_s, rtol=1e-12)
    assert warm.evaluations < cold.evaluations


def test_warm_start_survives_a_vehicle_entering():
    # The new vehicle adds four roots: the stale guesses must not hide them.
    solver = ModalSolver(modes=16)
    solver.solve(Scenario(anchor_bridge(), (half_car("A", 12.5),)))
    r = solver.solve(Scenario(anchor_bridge(), (half_car("A", 13.0), half_car("B", 47.5))))
    cold = solve(Scenario(anchor_bridge(), (half_car("A", 13.0), half_car("B", 47.5))), modes=16)
    assert r.warm_started and r.count_verified
    np.testing.assert_allclose(r.omegas_rad_s, cold.omegas_rad_s, rtol=1e-12)


def test_warm_start_from_an_unrelated_layout():
    far = solve(Scenario(Bridge((10.0,), 1.0e9, 1.0e3)), modes=5)
    sc = Scenario(anchor_bridge(), (half_car("A", 12.5),))
    r = solve(sc, modes=12, warm_start=far)
    np.testing.assert_allclose(r.omegas_rad_s, solve(sc, modes=12).omegas_rad_s, rtol=1e-12)
    assert r.count_verified


def test_warm_start_with_max_frequency():
    sc = Scenario(anchor_bridge(), (half_car("A", 12.5), half_car("B", 47.5)))
    first = solve(sc, max_frequency_hz=30.0)
    moved = Scenario(anchor_bridge(), (half_car("A", 13.0), half_car("B", 47.0)))
    warm = solve(moved, max_frequency_hz=30.0, warm_start=first)
    np.testing.assert_allclose(warm.omegas_rad_s,
                               solve(moved, max_frequency_hz=30.0).omegas_rad_s, rtol=1e-12)
    assert warm.count_verified
