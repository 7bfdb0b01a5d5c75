"""The ROS-free monitoring logic: comparison grades, change detection, parameter parsing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_modal import BridgeModalError
from bridge_modal.monitoring import TrafficState, compare, parse_parameters, validate_measured
from conftest import ANCHOR_VEHICLE, anchor_bridge

PRED = [4.0, 6.0, 8.0]
BARE = [4.1, 6.1, 8.1]


def grade(measured, age=0.0):
    return [s.level for s in compare(PRED, BARE, np.array(measured), age, warn_percent=1.0,
                                     error_percent=3.0, timeout_s=10.0)]


def test_levels_by_deviation():
    assert grade([4.02, 6.09, 8.4]) == ["OK", "WARN", "ERROR"]


def test_each_measurement_matches_one_mode_and_far_ones_do_not_match():
    # 6.01 is nearest to mode 2 only; nothing is within 15 % of 8.0.
    st = compare(PRED, BARE, np.array([4.0, 6.01, 12.0]), 0.0, warn_percent=1.0,
                 error_percent=3.0, timeout_s=10.0)
    assert [s.measured_hz for s in st[:2]] == [4.0, 6.01]
    assert math.isnan(st[2].measured_hz) and st[2].level == "WARN"


def test_stale_when_old_or_missing():
    assert grade([4.0, 6.0, 8.0], age=11.0) == ["STALE"] * 3
    assert [s.level for s in compare(PRED, BARE, None, math.inf, warn_percent=1.0,
                                     error_percent=3.0, timeout_s=10.0)] == ["STALE"] * 3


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
