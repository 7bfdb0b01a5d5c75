"""The ROS-free monitoring logic: comparison grades, change detection, parameter parsing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_modal import BridgeModalError
from bridge_modal.core.model import Vehicle
from bridge_modal.monitoring import (SolveSchedule, TrafficState, compare, parse_parameters,
                                     validate_measured)
from conftest import ANCHOR_VEHICLE, anchor_bridge

PRED = [4.0, 6.0, 8.0]
BARE = [4.1, 6.1, 8.1]


def grade(measured, age=0.0):
    return [s.level for s in compare(PRED, BARE, np.array(measured), age, warn_percent=1.0,
                                     error_percent=3.0, timeout_s=10.0)]


def test_levels_by_deviation():
    assert grade([4.02, 6.09, 8.3]) == ["OK", "WARN", "ERROR"]


def test_each_measurement_matches_one_mode_and_far_ones_do_not_match():
    # 6.01 is nearest to mode 2 only; nothing is within 5 % of 8.0 (8.5 is 6.25 % off).
    st = compare(PRED, BARE, np.array([4.0, 6.01, 8.5]), 0.0, warn_percent=1.0,
                 error_percent=3.0, timeout_s=10.0)
    assert [s.measured_hz for s in st[:2]] == [4.0, 6.01]
    assert [s.reason for s in st[:2]] == ["", ""]
    # Not identified in a fresh measurement: STALE with the reason, never WARN.
    assert math.isnan(st[2].measured_hz) and st[2].level == "STALE"
    assert st[2].reason == "not identified (no measured frequency within 5 %)"


def test_stale_when_old_or_missing():
    assert grade([4.0, 6.0, 8.0], age=11.0) == ["STALE"] * 3
    assert [s.level for s in compare(PRED, BARE, None, math.inf, warn_percent=1.0,
                                     error_percent=3.0, timeout_s=10.0)] == ["STALE"] * 3
    assert {s.reason for s in compare(PRED, BARE, np.array([4.0]), 11.0, warn_percent=1.0,
                                      error_percent=3.0, timeout_s=10.0)} == {
        "no recent measurement"}


def test_compensated_and_shift():
    s = compare(PRED, BARE, np.array([4.04]), 0.0, warn_percent=1.0, error_percent=3.0,
                timeout_s=10.0)[0]
    assert s.compensated_hz == pytest.approx(4.04 * 4.1 / 4.0)
    assert s.traffic_shift_percent == pytest.approx((4.0 - 4.1) / 4.1 * 100)
    assert s.deviation_percent == pytest.approx(1.0)


def test_change_detection():
    t = TrafficState(anchor_bridge(), position_tolerance_m=0.05)
    t.update_parameters("A", {k: repr(v) for k, v in ANCHOR_VEHICLE.items()})
    sc = t.scenario(["A"], [10.0])
    assert t.changed(sc)
    t.mark_solved(sc)
    assert not t.changed(t.scenario(["A"], [10.04]))
    assert t.changed(t.scenario(["A"], [10.06]))
    assert t.changed(t.scenario([], []))
    t.update_parameters("A", {**{k: repr(v) for k, v in ANCHOR_VEHICLE.items()},
                              "body_mass": "25000"})
    assert t.changed(t.scenario(["A"], [10.0]))
    # Each layout's vehicle is the announced one at the reported place, new parameters
    # included, and a bad position is refused naming the vehicle.
    v = t.scenario(["A"], [12.5]).vehicles[0]
    assert (v.x, v.body_mass, v.wheelbase) == (12.5, 25000.0, ANCHOR_VEHICLE["wheelbase"])
    assert v == Vehicle(id="A", x=12.5, **{**ANCHOR_VEHICLE, "body_mass": 25000.0})
    with pytest.raises(BridgeModalError, match="vehicle 'A': x: must be finite"):
        t.scenario(["A"], [float("nan")])


@pytest.mark.parametrize("values, needle", [
    ({"colour": "red"}, "unknown parameter key 'colour'"),
    ({"class": "bus"}, "unknown vehicle class 'bus'"),
    ({k: repr(v) for k, v in ANCHOR_VEHICLE.items() if k != "wheelbase"},
     "missing parameter 'wheelbase'"),
])
def test_parameter_errors(values, needle):
    with pytest.raises(BridgeModalError, match=needle):
        parse_parameters("A", values, {})


def test_class_with_override():
    p = parse_parameters("A", {"class": "truck", "body_mass": "30000"},
                         {"truck": dict(ANCHOR_VEHICLE)})
    assert p["body_mass"] == 30000.0 and p["wheelbase"] == ANCHOR_VEHICLE["wheelbase"]


@pytest.mark.parametrize("data, needle", [([2.0, 1.0], "ascending"), ([0.0], "> 0 Hz"),
                                          ([math.nan], "finite")])
def test_measured_validation(data, needle):
    with pytest.raises(BridgeModalError, match=needle):
        validate_measured(data)


def _run_schedule(schedule: SolveSchedule, arrivals: list[float], solve_s: float,
                  end_s: float, step_s: float = 1e-4) -> list[tuple[float, float]]:
    """Drive a schedule like the node's solver thread, on a simulated clock: layouts arrive at
    ``arrivals`` (s), a solve takes ``solve_s``. Returns (start, arrival of the layout solved)."""
    started, pending, i, t, busy_until = [], None, 0, 0.0, -1.0
    while t < end_s:
        while i < len(arrivals) and arrivals[i] <= t:
            schedule.arrived(arrivals[i])
            pending, i = arrivals[i], i + 1
        if pending is not None and t >= busy_until and schedule.wait_s(t) <= 0:
            schedule.started(t)
            started.append((t, pending))
            pending, busy_until = None, t + solve_s
        t += step_s
    return started


def test_schedule_caps_the_rate_and_solves_fresh_layouts_in_phase_with_the_input():
    # 50 layouts/s, cap 20/s, 8 ms solves: a solved layout has waited at most FRESH periods.
    period, cap = 0.02, 20.0
    arrivals = [k * period for k in range(500)]
    starts = _run_schedule(SolveSchedule(cap), arrivals, 0.008, 10.0)
    t = np.array([s for s, _ in starts])
    waited = np.array([s - a for s, a in starts])
    assert np.all(np.diff(t) >= 1.0 / cap - 1e-9)
    assert np.all(waited[2:] <= SolveSchedule.FRESH * period + 2e-4)
    # Every third layout: the first arrival after each 50 ms interval.
    assert len(starts) == pytest.approx(10.0 / (3 * period), abs=2)


def test_schedule_without_a_period_or_successor_solves_the_pending_layout():
    sch = SolveSchedule(20.0)
    sch.arrived(1.0)
    assert sch.wait_s(1.0) == 0.0             # no period known: nothing waits
    sch.started(1.0)
    assert sch.wait_s(1.01) == pytest.approx(0.04)
    for k in range(1, 6):
        sch.arrived(1.0 + 0.02 * k)
    assert sch.period_s == pytest.approx(0.02)
    # The last layout (1.10 s) gets no successor: it is taken once 1 + SLACK periods passed.
    assert sch.wait_s(1.109) > 0
    assert sch.wait_s(1.10 + (1 + SolveSchedule.SLACK) * 0.02 + 1e-9) == 0.0
    # A layout a measurement waits for is not left for its successor; the cap still holds.
    assert sch.wait_s(1.109, urgent=True) == 0.0
    sch.started(1.109)
    assert sch.wait_s(1.12, urgent=True) == pytest.approx(0.039)
    # A layout re-tried after new parameters is fresh and does not disturb the period.
    sch.arrived(1.30, periodic=False)
    assert sch.wait_s(1.30) == 0.0 and sch.period_s == pytest.approx(0.02)


def test_schedule_after_a_burst_ends_with_the_newest_layout():
    arrivals = [k * 0.001 for k in range(2000)]             # 1 kHz for 2 s, then silence
    starts = _run_schedule(SolveSchedule(20.0), arrivals, 0.008, 3.0)
    assert starts[-1][1] == arrivals[-1]
    assert starts[-1][0] - arrivals[-1] <= 0.05 + 1e-3



def test_traffic_state_forgets_vehicles_long_gone_and_keeps_the_current_ones():
    from bridge_modal.monitoring import TrafficState
    from bridge_modal.core.model import Bridge
    classes = {"car": dict(wheel_mass_1=45.0, wheel_mass_2=45.0, body_mass=1400.0,
                           body_pitch_inertia=2000.0, suspension_stiffness_1=2.5e4,
                           suspension_stiffness_2=2.5e4, tyre_stiffness_1=2.0e5,
                           tyre_stiffness_2=2.0e5, wheelbase=2.7, cg_fraction=0.45)}
    ts = TrafficState(Bridge([30.0], 1e10, 1e4), classes, forget_after_s=3600.0)
    # A day of traffic: 10 000 distinct vehicles, each announced and seen for a minute.
    for k in range(10_000):
        t = k * 8.64
        vid = f"v{k}"
        ts.update_parameters(vid, {"class": "car"}, stamp_s=t)
        ts.scenario([vid], [5.0], stamp_s=t)
    # Only the last hour's vehicles (and none older) are remembered.
    assert 400 <= len(ts.params) <= 430
    assert "v9999" in ts.params and "v0" not in ts.params
    assert set(ts.params) == set(ts._seen)


def test_one_layout_stamped_days_ahead_neither_forgets_the_traffic_nor_stops_pruning():
    from bridge_modal.core.model import Bridge
    truck = dict(ANCHOR_VEHICLE, body_mass=30000.0)
    ts = TrafficState(Bridge((30.0,), 1e10, 1e4), {"truck": truck, "car": dict(ANCHOR_VEHICLE)},
                      default_class="car", forget_after_s=3600.0)
    ts.update_parameters("t1", {"class": "truck"}, stamp_s=0.0)
    for k in range(10):
        ts.scenario(["t1"], [5.0 + k], stamp_s=10.0 * k)
        assert ts.stamp_note == ""
    # One layout two days ahead (a clock glitch): named, and the truck is still a truck.
    ts.scenario(["t1"], [16.0], stamp_s=100.0 + 2 * 86400.0)
    assert "+172" in ts.stamp_note and "not used to forget" in ts.stamp_note
    sc = ts.scenario(["t1"], [17.0], stamp_s=110.0)
    assert ts.stamp_note == "" and "t1" not in ts.defaulted
    assert sc.vehicles[0].body_mass == 30000.0
    # Pruning goes on at the right time: a day of new vehicles later, only the last hour's.
    for k in range(10_000):
        t = 200.0 + k * 8.64
        ts.update_parameters(f"v{k}", {"class": "car"}, stamp_s=t)
        ts.scenario([f"v{k}"], [5.0], stamp_s=t)
    assert 400 <= len(ts.params) <= 440 and "t1" not in ts.params


def test_a_vehicle_is_reported_as_defaulted_only_after_the_grace_without_parameters():
    # Over DDS a vehicle's first position can overtake its announcement by milliseconds: it is
    # modelled as the default class meanwhile, but only one still without parameters after
    # DEFAULT_GRACE_S gets a log line, and that once.
    from bridge_modal.core.model import Bridge
    from bridge_modal.monitoring.traffic import DEFAULT_GRACE_S
    car = dict(ANCHOR_VEHICLE)
    ts = TrafficState(Bridge((30.0,), 1e10, 1e4), {"car": car}, default_class="car")
    t0 = 100.0
    ts.scenario(["late", "never"], [5.0, 12.0], stamp_s=t0)
    assert ts.defaulted == {"late", "never"} and ts.take_new_defaults(t0) == []
    ts.update_parameters("late", {"class": "car"}, stamp_s=t0 + 0.01)
    ts.scenario(["late", "never"], [5.2, 12.2], stamp_s=t0 + 0.02)
    assert ts.defaulted == {"never"} and ts.take_new_defaults(t0 + 0.02) == []
    ts.scenario(["late", "never"], [9.0, 16.0], stamp_s=t0 + DEFAULT_GRACE_S)
    assert ts.take_new_defaults(t0 + DEFAULT_GRACE_S) == ["never"]
    assert ts.take_new_defaults(t0 + 10 * DEFAULT_GRACE_S) == []
    assert ts.defaulted == {"never"}
