"""The pure monitor (monitoring.monitor.Monitor) that the node, the lifecycle node and the
replays drive: plain data in, what to publish out, every problem text said in one place."""

from __future__ import annotations

import math

import pytest

from bridge_modal.monitoring import MonitorSettings
from bridge_modal.monitoring.monitor import Monitor
from conftest import ANCHOR_VEHICLE, ROOT

L_M, EI, MASS = 5.0, 1.0e9, 1.0e4
T0 = 1_765_000_000_123_456_789          # a layout stamp, ns (exact through the monitor)


def closed_form_hz(n: int) -> float:
    """Simply supported Euler–Bernoulli span: f_n = n² π / (2 L²) · sqrt(EI / m)."""
    return n * n * math.pi / (2 * L_M ** 2) * math.sqrt(EI / MASS)


def settings(**extra) -> MonitorSettings:
    return MonitorSettings({"bridge.spans": [L_M], "bridge.flexural_rigidity": [EI],
                            "bridge.mass_per_length": [MASS], "modes": 3, **extra})


def announce(monitor: Monitor, *ids: str):
    return monitor.parameters([(vid, {k: repr(v) for k, v in ANCHOR_VEHICLE.items()})
                               for vid in ids])


def solve_now(monitor: Monitor):
    job = monitor.take_pending()
    assert job is not None
    return monitor.commit(monitor.predict(job))


def test_an_empty_deck_and_a_vehicle_standing_on_both_supports_give_the_bare_bridge():
    m = Monitor(settings())
    step = m.positions([], [], T0)
    assert step.wake and not step.problem
    out = solve_now(m)
    assert out.predicted_hz == pytest.approx([closed_form_hz(n) for n in (1, 2, 3)], rel=1e-9)
    assert m.prediction.stamp_ns == T0
    # Wheelbase 5 m = the span: wheels on the two supports do not move, so the bridge modes
    # are the bare ones (the vehicle's own modes, ~1-2 Hz, are not bridge modes).
    assert ANCHOR_VEHICLE["wheelbase"] == L_M
    announce(m, "A")
    m.positions(["A"], [0.0], T0 + 1)
    out = solve_now(m)
    assert out.predicted_hz == pytest.approx([closed_form_hz(n) for n in (1, 2, 3)], rel=1e-6)
    assert m.solves == 2


def test_a_layout_that_did_not_change_is_not_solved_again():
    m = Monitor(settings())
    announce(m, "A")
    m.positions(["A"], [1.0], T0)
    solve_now(m)
    m.positions(["A"], [1.01], T0 + 10**8)          # within position_tolerance_m (0.05 m)
    assert m.take_pending() is None and m.pending is None
    assert m.solves == 1


def test_bad_statuses_are_named_up_to_three_and_the_good_ones_kept():
    m = Monitor(settings())
    good = ("ok", {k: repr(v) for k, v in ANCHOR_VEHICLE.items()})
    bad = [(f"bad{i}", {**good[1], "body_mass": "-1"}) for i in range(5)]
    step = m.parameters(bad + [good])
    assert step.problem.startswith("vehicle parameters dropped: ")
    assert step.problem.endswith("(+2 more)")
    assert [f"'bad{i}'" in step.problem for i in range(5)] == [True] * 3 + [False] * 2
    assert step.problem.count("body_mass") == 3
    assert "ok" in m.traffic.params and "bad0" not in m.traffic.params
    assert m.meas.problem == step.problem and m.meas.problem_level.name == "WARN"


def test_invalid_positions_are_reported_by_field_and_the_last_prediction_stays():
    m = Monitor(settings())
    announce(m, "A")
    m.positions(["A"], [1.0], T0)
    first = solve_now(m).predicted_hz
    step = m.positions(["A", "A"], [1.0, 2.0], T0 + 1)
    assert step.problem == "vehicle positions dropped: vehicle positions: duplicate id 'A'"
    assert m.take_pending() is None
    assert m.prediction.predicted_hz == first


def test_a_solve_failure_of_any_kind_is_an_error_status_and_the_monitor_goes_on():
    m = Monitor(settings())
    announce(m, "A")
    m.positions(["A"], [1.0], T0)
    first = solve_now(m).predicted_hz

    def broken(scenario):
        raise FloatingPointError("overflow in the kernel")

    m.predictor.predict = broken
    m.positions(["A"], [3.0], T0 + 1)
    step = solve_now(m)
    assert step.problem == "solve failed (FloatingPointError): overflow in the kernel"
    assert step.predicted_hz is None and m.prediction.predicted_hz == first
    assert m.meas.problem_level.name == "ERROR"
    del m.predictor.predict                          # the class's method again
    m.positions(["A"], [3.0], T0 + 2)
    step = solve_now(m)
    assert step.predicted_hz is not None and step.predicted_hz != first
    assert m.meas.problem == ""                      # a good solve clears a solver problem


def test_a_solve_started_before_new_settings_is_dropped_and_its_layout_pending_again():
    m = Monitor(settings())
    announce(m, "A")
    m.positions(["A"], [1.0], T0)
    job = m.take_pending()
    m.with_settings(settings(modes=2))
    step = m.commit(m.predict(job))
    assert step.predicted_hz is None and m.prediction is None
    assert m.pending is not None and m.pending[0] == T0
    assert "A" in m.traffic.params                   # announcements survive new settings
    out = solve_now(m)
    assert len(out.predicted_hz) == 2


def test_a_measurement_waits_for_the_solve_of_its_layout_and_is_paired_by_it():
    m = Monitor(settings())
    announce(m, "A")
    m.positions(["A"], [1.0], T0)
    step = m.measured([closed_form_hz(1) * 0.99], T0 + 5)
    assert not step.paired                           # its layout is not solved yet
    out = solve_now(m)
    assert out.paired
    st = m.statuses(T0 + 6)
    assert st[0].measured_hz == pytest.approx(closed_form_hz(1) * 0.99)
    assert st[0].compared_hz == pytest.approx(out.predicted_hz[0])


def test_the_adapters_say_no_problem_text_of_their_own():
    # The monitor's problem texts are written once (monitoring/monitor.py); the node, the
    # lifecycle node and the replays only pass them on.
    texts = ("dropped:", "solve failed", "no prediction covers their window")
    for rel in ("bridge_modal/ros/node.py", "bridge_modal/ros/managed.py",
                "bridge_modal/replay.py", "bridge_modal/offline_monitor.py"):
        source = (ROOT / rel).read_text()
        for text in texts:
            assert text not in source, f"{rel} writes {text!r}"
