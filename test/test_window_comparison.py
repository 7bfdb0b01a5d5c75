"""A measurement identified over a window is compared with the prediction over that window:
the time-weighted mean of the predictions that held during it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_modal.io.bag import PARAMETERS_QOS, QoS, BagWriter
from bridge_modal.io.identified import identified_statuses, parse_identified
from bridge_modal.workflows.node_config import load_monitor_settings
from bridge_modal.monitoring import (MAX_HISTORY, MonitorSettings, PredictionHistory,
                                     WindowedMeasurements)
from bridge_modal.oma import IdentifiedMode
from bridge_modal.replay import replay
from conftest import ROOT


def test_window_statistics_are_time_weighted():
    h = PredictionHistory(keep_s=100.0)
    h.add(0.0, (1.0, 10.0))
    h.add(10.0, (3.0, 10.0))
    h.add(20.0, (1.0, 40.0))
    w = h.window(5.0, 25.0)
    # 5 s of 1, 10 s of 3, 5 s of 1 → 2.0; 15 s of 10, 5 s of 40 → 17.5.
    assert w.mean_hz == pytest.approx((2.0, 17.5))
    assert (w.min_hz, w.max_hz, w.layouts, w.coverage) == ((1.0, 10.0), (3.0, 40.0), 3, 1.0)
    assert w.std_hz[0] == pytest.approx(1.0)
    early = h.window(-10.0, 5.0)
    assert early.coverage == pytest.approx(1 / 3) and early.mean_hz == (1.0, 10.0)
    assert h.window(-20.0, -10.0) is None
    assert h.window(15.0, 15.0).mean_hz == (3.0, 10.0)


def test_history_is_bounded_in_time_and_count():
    h = PredictionHistory(keep_s=50.0)
    for k in range(1000):
        h.add(float(k), (float(k),))
    assert len(h) == 51                       # 949 … 999: the last 50 s and its start
    assert h.window(960.0, 999.0).mean_hz[0] == pytest.approx(979.5, abs=0.5)
    big = PredictionHistory(keep_s=1e9)
    for k in range(MAX_HISTORY + 10):
        big.add(float(k), (1.0,))
    assert len(big) == MAX_HISTORY


def test_plain_arrays_are_duplicates_while_stamped_windows_arrive():
    s = MonitorSettings({"bridge.spans": [20.0], "bridge.flexural_rigidity": [1e10],
                         "bridge.mass_per_length": [1e4], "measurement_window_s": 30.0,
                         "measurement_timeout_s": 10.0})
    wm = WindowedMeasurements(s)
    wm.predicted(0.0, (2.0,))
    wm.predicted(20.0, (4.0,))
    assert wm.plain(30.0, now_s=100.0).mean_hz[0] == pytest.approx((2.0 * 20 + 4.0 * 10) / 30)
    assert wm.stamped(10.0, 30.0, now_s=101.0).mean_hz[0] == pytest.approx(3.0)
    assert wm.plain(30.0, now_s=105.0) is None          # the stamped output is arriving
    assert wm.plain(30.0, now_s=112.0) is not None      # … and has stopped


def _bag_with_windows(path, windows):
    """A bag: one truck moving over 2 × 20 m at 10 m/s, layouts at 10 Hz for 12 s, and
    identified-modes messages over the given windows (s)."""
    t0 = 1_780_300_800 * 10**9
    with BagWriter(path) as w:
        w.add_topic("/traffic/vehicle_positions", "sensor_msgs/msg/JointState", QoS())
        w.add_topic("/traffic/vehicle_parameters", "diagnostic_msgs/msg/DiagnosticArray",
                    PARAMETERS_QOS)
        w.add_topic("/modal/identified_modes", "diagnostic_msgs/msg/DiagnosticArray", QoS())
        st = lambda t: {"sec": (t0 + t) // 10**9, "nanosec": (t0 + t) % 10**9}  # noqa: E731
        w.write("/traffic/vehicle_parameters", {"header": {"stamp": st(0), "frame_id": ""},
                "status": [{"level": 0, "name": "t", "message": "", "hardware_id": "",
                            "values": [{"key": "class", "value": "paper_truck"}]}]}, t0)
        events = [(int(k * 1e8), "layout") for k in range(121)]
        events += [(int(b * 1e9) + 1, ("window", a, b)) for a, b in windows]
        for t, ev in sorted(events, key=lambda e: e[0]):
            if ev == "layout":
                w.write("/traffic/vehicle_positions", {
                    "header": {"stamp": st(t), "frame_id": "deck"}, "name": ["t"],
                    "position": [-4.0 + 10.0 * t * 1e-9], "velocity": [10.0], "effort": []},
                    t0 + t)
            else:
                _, a, b = ev
                mode = IdentifiedMode(7.0, 0.01, 0.01, math.nan, 0.99, (1.0,), 10)
                w.write("/modal/identified_modes", {
                    "header": {"stamp": st(int(b * 1e9)), "frame_id": ""},
                    "status": identified_statuses("/id", t0 + int(a * 1e9), t0 + int(b * 1e9),
                                                  [mode], ["a"], 50.0)}, t0 + t)
    return t0


def test_replay_compares_identified_windows_with_the_window_mean(tmp_path):
    path = tmp_path / "w.mcap"
    windows = [(0.0, 4.0), (2.0, 8.0), (5.0, 11.0)]
    _bag_with_windows(path, windows)
    settings = load_monitor_settings(ROOT / "config" / "two_span_paper.yaml")
    res = replay(path, settings)
    rows = [r for r in res.rows if r.event == "measurement"]
    assert len(rows) == len(windows)
    t = np.array([p[0] for p in res.predictions]) - res.predictions[0][0]
    f1 = np.array([p[1][0] for p in res.predictions])
    for row, (a, b) in zip(rows, windows):
        # Oracle: integrate the piecewise-constant first-mode prediction over [a, b] here.
        edges = np.clip(np.append(t, np.inf), a, b)
        mean = float(np.sum(np.diff(edges) * f1) / (b - a))
        assert row.modes[0].compared_hz == pytest.approx(mean, rel=1e-12)
        assert row.modes[0].measured_hz == 7.0 or math.isnan(row.modes[0].measured_hz)
    # The instants differ from the windows: the comparison is not the arrival's layout.
    assert any(abs(r.modes[0].compared_hz - r.modes[0].predicted_hz) > 1e-4 for r in rows)


def test_identified_modes_round_trip_and_bad_ones_are_named():
    mode = IdentifiedMode(4.2, 0.01, 0.003, 0.001, 0.98, (1.0, -0.5), 20)
    sts = identified_statuses("/x", 10, 20, [mode], ["a", "b"], 60.0, ["sensor c: silent"])
    w = parse_identified(sts)
    assert (w.start_ns, w.end_ns, w.frequencies_hz, w.frequency_std_hz) == (10, 20, (4.2,),
                                                                           (0.003,))
    assert sts[0]["level"] == 1 and "sensor c: silent" in sts[0]["message"]
    from bridge_modal.errors import BridgeModalError
    with pytest.raises(BridgeModalError, match="window end 10 is not after its start 20"):
        parse_identified(identified_statuses("/x", 20, 10, [mode], ["a"], 60.0))
    with pytest.raises(BridgeModalError, match="first status must be the window"):
        parse_identified(sts[1:])


def test_replay_chooses_the_counterpart_by_shape_and_does_not_grade_a_split_mode(tmp_path):
    from bridge_modal import Scenario, solve
    settings = load_monitor_settings(ROOT / "config" / "two_span_paper.yaml")
    f1, f2 = solve(Scenario(settings.bridge), modes=2).frequencies_hz
    # Sensors at 10 m and 30 m of 2 × 20 m: mode 1 is antisymmetric (+, −), mode 2 symmetric.
    mk = lambda f, sh: IdentifiedMode(float(f), 0.01, 0.001, math.nan, 1.0, sh, 10)  # noqa
    modes = [mk(f1 * 1.002, (1.0, 1.0)),          # nearest to mode 1, but mode 2's shape
             mk(f1 * 1.010, (1.0, -1.0)),         # mode 1's shape: the counterpart
             mk(f2 * 0.990, (1.0, 0.98)), mk(f2 * 1.012, (0.97, 1.0))]   # mode 2, split
    t0 = 1_780_300_800 * 10**9
    path = tmp_path / "shapes.mcap"
    with BagWriter(path) as w:
        w.add_topic("/traffic/vehicle_positions", "sensor_msgs/msg/JointState", QoS())
        w.add_topic("/modal/identified_modes", "diagnostic_msgs/msg/DiagnosticArray", QoS())
        for k in range(50):
            t = t0 + k * 10**8
            w.write("/traffic/vehicle_positions", {
                "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": ""},
                "name": [], "position": [], "velocity": [], "effort": []}, t)
        end = t0 + 4 * 10**9
        w.write("/modal/identified_modes", {
            "header": {"stamp": {"sec": end // 10**9, "nanosec": 0}, "frame_id": ""},
            "status": identified_statuses("/id", t0 + 10**9, end, modes, ["a", "b"], 50.0,
                                          positions_m=[10.0, 30.0])}, end + 1)
    row = [r for r in replay(path, settings).rows if r.event == "measurement"][0]
    m1, m2 = row.modes[0], row.modes[1]
    assert m1.measured_hz == pytest.approx(f1 * 1.010)             # by shape, not nearest
    assert m1.deviation_percent == pytest.approx(1.0, rel=1e-6)
    assert m1.level == ("ERROR" if settings.error_deviation_percent <= 1.0 else
                        "WARN" if settings.warn_deviation_percent <= 1.0 else "OK")
    assert m2.note == "split" and m2.level == "STALE" and math.isnan(m2.measured_hz)
    assert m2.reason.startswith("ambiguous")
