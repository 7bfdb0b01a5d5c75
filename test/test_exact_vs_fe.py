"""Exact vs FE on random layouts (property-based): two independent methods must agree."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from bridge_modal import solve
from bridge_modal.core.model import Bridge, Scenario
from conftest import half_car

spans = st.lists(st.floats(12.0, 40.0), min_size=1, max_size=4)


@st.composite
def layouts(draw):
    sp = draw(spans)
    n = len(sp)
    ei = draw(st.lists(st.floats(5e10, 2e11), min_size=n, max_size=n))
    m = draw(st.lists(st.floats(5e3, 2e4), min_size=n, max_size=n))
    bridge = Bridge(tuple(sp), tuple(ei), tuple(m))
    length = sum(sp)
    n_veh = draw(st.integers(0, 4))
    vehicles = []
    for i in range(n_veh):
        x = draw(st.floats(-4.0, length))
        a = draw(st.floats(2.0, 8.0))
        mb = draw(st.floats(2e3, 4e4))
        kt = draw(st.floats(2e5, 5e6))
        vehicles.append(half_car(f"v{i}", x, wheelbase=a, body_mass=mb,
                                 suspension_stiffness_1=kt,
                                 suspension_stiffness_2=kt * draw(st.floats(0.5, 2.0)),
                                 cg_fraction=draw(st.floats(0.2, 0.8))))
    # Keep every wheel ≥ 5 cm from other wheels and supports: FE elements of a few micrometres
    # ruin FE itself (the exact solver's near-coincident case has its own convergence test).
    xs = sorted([v.x for v in vehicles] + [v.x2 for v in vehicles] + list(bridge.support_positions_m))
    assume(all(b - a >= 0.05 for a, b in zip(xs, xs[1:])))
    return Scenario(bridge, tuple(vehicles))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(layouts())
def test_exact_agrees_with_fe(scenario):
    ex = solve(scenario, modes=10)
    assert ex.count_verified, ex.problems
    # Hermite FE converges from above as (βh)⁴, but its round-off grows as (L/h)⁴·eps
    # (measured: 1.5e-7 low on a 12 m span with 315 elements), so the mesh balances the two.
    b = scenario.bridge
    c = min(np.sqrt(ei / m) for ei, m in zip(b.flexural_rigidity, b.mass_per_length))
    h = max(b.length_m / 300.0, min(0.4, 0.15 / np.sqrt(ex.omegas_rad_s[-1] / c)))
    fe = solve(scenario, modes=10, method="fe", max_element_length_m=h)
    assert fe.count_verified, fe.problems
    np.testing.assert_allclose(ex.omegas_rad_s, fe.omegas_rad_s, rtol=5e-6)  # no missed or extra root: those are O(1)
    assert np.all(fe.omegas_rad_s >= ex.omegas_rad_s * (1 - 1e-6))
