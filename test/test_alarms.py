"""Baseline, limits and persistence: synthetic data with known truth, the mast's real data,
the baseline file, and the CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from bridge_modal.errors import BridgeModalError
from bridge_modal.workflows.baseline_file import BaselineStore, load_baseline, write_baseline
from bridge_modal.workflows.windows_table import load_csv
from bridge_modal.monitoring.alarms import Limits, Persistence, exceed_probability, window_rate
from bridge_modal.monitoring.baseline import TrainingSet, fit_baseline
from bridge_modal.monitoring.health import (HealthMonitor, HealthSettings, assess_series,
                                            open_health, summarise)
from bridge_modal.monitoring.temperature import TemperatureHistory, WindowTemperature
from conftest import ROOT

MAST = ROOT / "docs" / "data" / "mast"
HOUR = 3600.0


def thermal_data(n=400, seed=1, knot=0.0, noise=0.002, hinge=0.03):
    """Three modes, linear in T with a freezing hinge at ``knot``: the truth is known."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * HOUR
    T = 5.0 + 12.0 * np.sin(2 * np.pi * np.arange(n) / 300.0) + rng.normal(0, 1.0, n)
    a = np.array([2.0, 3.0, 5.0])
    b = np.array([-0.002, -0.003, -0.005])
    F = a + np.outer(T, b) + hinge * np.maximum(0.0, knot - T)[:, None] \
        + rng.normal(0, noise, (n, 3))
    return t, F, T, a, b


# --- limits --------------------------------------------------------------------------------
def test_exceed_probability_matches_the_binomial_closed_forms():
    r = 1e-3
    assert exceed_probability(r, 1, 1) == pytest.approx(r, rel=1e-9)
    assert exceed_probability(r, 3, 3) == pytest.approx(r ** (1 / 3), rel=1e-9)
    q = exceed_probability(r, 2, 3)
    assert 3 * q ** 2 - 2 * q ** 3 == pytest.approx(r, rel=1e-9)
    assert window_rate(2 * HOUR, 30.0) == pytest.approx(1 / 360)
    with pytest.raises(BridgeModalError, match="persistence"):
        exceed_probability(r, 3, 2)
    with pytest.raises(BridgeModalError, match="too far apart"):
        exceed_probability(1.5, 1, 1)


def test_t2_limit_is_the_f_quantile_of_a_new_observation():
    lim = Limits.of(HOUR, 30.0, 1, 1, 3, 50)
    # Oracle: Hotelling's T² of a new observation, p (N+1)(N-1) / (N (N-p)) F(p, N-p).
    expected = 3 * 51 * 49 / (50 * 47) * stats.f.isf(lim.q_t2, 3, 47)
    assert lim.t2_limit(3) == pytest.approx(expected)
    # The stated rate is shared by three alarms: novelty, the per-mode limits and drift.
    assert lim.q_t2 == pytest.approx(HOUR / (30 * 86400) / 3)


def test_healthy_gaussian_windows_alarm_at_the_stated_rate_on_average_over_trainings():
    # Independent Gaussian residuals: averaged over training periods, the realised alarm rate
    # is the stated one (a union bound over T² and the modes: at most it, and close to it).
    # One training period's limits carry its own sampling error, so several are averaged.
    stated = 1 / 500                              # one alarm per 500 windows
    s = HealthSettings(false_alarm_days=500 * HOUR / 86400, k=2, n=3, modes=3)
    alarms = assessed = 0
    for seed in range(16):
        rng = np.random.default_rng(seed)
        F = np.array([2.0, 3.0, 5.0]) + rng.normal(0, 0.01, (300, 3))
        b = fit_baseline(TrainingSet.of(np.arange(300) * HOUR, F), "mean")
        x = np.array([2.0, 3.0, 5.0]) + rng.normal(0, 0.01, (2000, 3))
        summ = summarise(assess_series(b, s, np.arange(2000) * HOUR, x, np.full(2000, np.nan)))
        alarms += summ.alarm_windows
        assessed += summ.assessed
    assert assessed == 32_000
    assert 0.6 * stated <= alarms / assessed <= 1.25 * stated


def test_persistence_needs_k_of_the_last_n():
    p = Persistence(2, 3)
    assert [p.push(x) for x in (True, False, False, True, False, True, True)] == \
        ["WARN", "OK", "OK", "WARN", "OK", "ERROR", "ERROR"]


# --- baseline models -----------------------------------------------------------------------
def test_temperature_model_recovers_slopes_and_the_freezing_knot():
    t, F, T, a, b = thermal_data()
    base = fit_baseline(TrainingSet.of(t, F, T), "temperature")
    assert abs(base.knot_c - 0.0) <= 1.0
    assert np.allclose(base.coefficients[:, 1], b, atol=3e-4)
    assert np.allclose(base.coefficients[:, 2], 0.03, atol=3e-3)
    # The residual is the noise, not the temperature swing.
    assert np.all(base.cv_rms_hz < 0.0026)
    assert np.all(base.raw_std_hz > 5 * base.cv_rms_hz)


def test_no_hinge_is_chosen_for_linear_data_and_outliers_are_rejected():
    t, F, T, a, b = thermal_data(hinge=0.0)
    F[[10, 50, 90], 1] += 0.2                    # three mis-identified windows
    base = fit_baseline(TrainingSet.of(t, F, T), "temperature")
    assert math.isnan(base.knot_c)
    assert base.rejected[1] >= 3
    assert np.allclose(base.coefficients[:, 0], a, atol=2e-3)
    assert np.allclose(base.coefficients[:, 1], b, atol=3e-4)


def test_factor_model_removes_a_hidden_common_driver():
    # No temperature given: the modes move together with a hidden factor.
    t, F, T, a, b = thermal_data(hinge=0.0)
    base = fit_baseline(TrainingSet.of(t, F), "factor", factors=1)
    assert np.all(base.cv_rms_hz < 0.4 * base.raw_std_hz)
    h = HealthMonitor(HealthSettings(model="factor", modes=3, k=1, n=1), base)
    ok = h.assess(1e7, F[5], None)
    shifted = F[5].copy()
    shifted[1] *= 0.98                           # one mode off the common pattern by 2 %
    bad = h.assess(1e7 + HOUR, shifted, None)
    assert ok.level == "OK" and bad.level == "ERROR"


def test_training_needs_enough_windows_and_a_temperature():
    t, F, T, *_ = thermal_data(n=15)
    with pytest.raises(BridgeModalError, match="at least 15 windows"):
        fit_baseline(TrainingSet.of(t[:12], F[:12], T[:12]), "temperature")
    t, F, T, *_ = thermal_data(n=40)
    with pytest.raises(BridgeModalError, match="have a temperature"):
        fit_baseline(TrainingSet.of(t, F), "temperature")


# --- the health state machine ---------------------------------------------------------------
def test_modes_are_training_until_a_baseline_exists_then_judged(tmp_path):
    t, F, T, *_ = thermal_data(n=120)
    store = BaselineStore(tmp_path / "b.json")
    s = HealthSettings(baseline_file=str(store.path), modes=3, training_windows=100)
    h, level, text = open_health(s, store)
    assert h.state == "TRAINING" and level == "OK" and "after 100 windows" in text
    for i in range(99):
        a = h.assess(t[i], F[i], WindowTemperature(T[i], 1))
        assert a.state == "TRAINING" and a.mode_levels == ("STALE",) * 3
        assert "TRAINING" in a.message
    assert not store.path.exists()
    a = h.assess(t[99], F[99], WindowTemperature(T[99], 1))
    assert h.state == "MONITORING" and store.path.exists()
    assert "baseline fitted" in a.message
    # The training log is kept under a dated name, never deleted.
    assert list(tmp_path.glob("b.json.training.done-*.jsonl"))
    a = h.assess(t[100], F[100], WindowTemperature(T[100], 1))
    assert a.level == "OK" and all(x == "OK" for x in a.mode_levels)
    # Restart: the baseline is reloaded, nothing to train.
    h2, level, _ = open_health(s, store)
    assert h2.state == "MONITORING" and level == "OK"
    assert np.allclose(h2.baseline.coefficients, h.baseline.coefficients)


def test_one_bad_window_warns_and_a_persistent_shift_alarms():
    t, F, T, *_ = thermal_data(n=300)
    base = fit_baseline(TrainingSet.of(t[:200], F[:200], T[:200]))
    h = HealthMonitor(HealthSettings(modes=3, k=2, n=3, ewma_lambda=0.0), base)
    levels = []
    for i in range(200, 230):
        f = F[i].copy()
        if i == 205 or i >= 220:
            f[0] *= 0.99                          # 1 % down: 20 mHz against a 2 mHz noise
        levels.append(h.assess(t[i], f, WindowTemperature(T[i], 1)).level)
    assert levels[5] == "WARN" and "ERROR" not in levels[:20]
    assert levels[20] == "WARN" and levels[21:] == ["ERROR"] * 9


def test_a_small_persistent_shift_is_caught_by_the_drift_index_when_it_should():
    # A 1.5 σ shift of mode 1: no single window exceeds, the EWMA of the residuals does. Oracle:
    # the EWMA of a constant shift d after k windows is d (1 − (1 − λ)^k); the window is in
    # alarm once its T² under λ/(2 − λ) Σ + Σ/N passes the χ²(3) quantile at a third of the
    # stated rate (module doc of monitoring/alarms.py).
    t, F, T, *_ = thermal_data(n=300)
    base = fit_baseline(TrainingSet.of(t[:200], F[:200], T[:200]))
    lam, days = 0.1, 30.0
    h = HealthMonitor(HealthSettings(modes=3, ewma_lambda=lam, false_alarm_days=days), base)
    S = base.residual_cov
    shift = np.array([1.5 * np.sqrt(S[0, 0]), 0.0, 0.0])
    N = min(base.windows)
    # The drift index's limit is the χ²(3) quantile at its share of the stated rate (below
    # what 200 windows hold, so the model's), and its variance that of an EWMA of AR(1)
    # residuals with the training's lag-1 correlation ρ.
    cal = h.limits.calibration
    assert cal.alarms[2].method == "model"
    limit = stats.chi2.isf(base.window_period_s / (days * 86400) / 3, 3)
    rho, a = cal.lag1_correlation, 1 - lam
    scale = lam / (2 - lam) * (1 + a * rho) / (1 - a * rho) + (1 + rho) / ((1 - rho) * N)
    expected_first = None
    for k in range(1, 200):
        zk = shift * (1 - (1 - lam) ** k)
        if zk @ np.linalg.solve(S * scale, zk) > limit:
            expected_first = k
            break
    first = None
    for k in range(1, 200):
        T_k = float(T[200 + k % 100])
        f = base.expected(T_k) + shift
        a = h.assess(t[-1] + k * HOUR, f, WindowTemperature(T_k, 1))
        assert a.t2 < a.t2_limit                        # no single window says it
        if a.level == "ERROR":
            first = k
            assert "drift" in a.message and "mode 1" in a.message
            break
    assert expected_first is not None and expected_first > 3 and first == expected_first


def test_a_window_without_temperature_is_not_assessed_and_says_why():
    t, F, T, *_ = thermal_data(n=100)
    h = HealthMonitor(HealthSettings(modes=3), fit_baseline(TrainingSet.of(t, F, T)))
    a = h.assess(1e7, F[0], WindowTemperature(math.nan, 0, ("deck_1",)))
    assert a.level == "STALE" and "no valid temperature" in a.message and "deck_1" in a.message
    a = h.assess(1e7, F[0], WindowTemperature(60.0, 1))
    assert "outside the training range" in a.message


def test_temperature_readings_are_validated_and_go_stale():
    th = TemperatureHistory(timeout_s=600.0)
    for bad, text in ((math.nan, "finite"), (-100.0, "plausible"), (100.0, "plausible")):
        with pytest.raises(BridgeModalError, match=text):
            th.add(0.0, bad, "deck_1")
    th.add(0.0, 10.0, "deck_1")
    th.add(50.0, 12.0, "deck_1")
    th.add(40.0, 20.0, "deck_2")
    w = th.window(0.0, 100.0)
    assert w.mean_c == pytest.approx((11.0 + 20.0) / 2) and w.sensors == 2
    w = th.window(500.0, 700.0)       # last readings 650 / 660 s before the end
    assert w.sensors == 0 and set(w.stale) == {"deck_1", "deck_2"} and math.isnan(w.mean_c)
    with pytest.raises(BridgeModalError, match="older"):
        th.add(10.0, 11.0, "deck_1")


def test_temperature_history_keeps_a_day_not_months():
    # One reading every 5 minutes for 30 days: a day and the timeout are kept (plus the
    # reading before them), and the last hour's window is still the hour's mean.
    th = TemperatureHistory(timeout_s=3600.0)
    step, days = 300.0, 30
    for k in range(int(days * 86400 / step) + 1):
        th.add(k * step, 10.0 + (k % 12))
    assert len(th) == int((86400 + 3600) / step) + 1
    end = days * 86400.0
    inside = [10.0 + (k % 12) for k in range(int(days * 86400 / step) + 1)
              if end - 3600.0 <= k * step <= end]
    assert th.window(end - 3600.0, end).mean_c == pytest.approx(sum(inside) / len(inside))


# --- the file ------------------------------------------------------------------------------
def test_baseline_file_round_trips_and_is_never_overwritten(tmp_path):
    t, F, T, *_ = thermal_data()
    base = fit_baseline(TrainingSet.of(t, F, T), bridge={"spans": [20.0]})
    p = tmp_path / "b.json"
    p.write_text("yesterday's baseline\n")
    write_baseline(p, base)
    aside = list(tmp_path.glob("b.replaced-*.json"))
    assert len(aside) == 1 and aside[0].read_text() == "yesterday's baseline\n"
    back = load_baseline(p)
    assert back.knot_c == base.knot_c and back.bridge == {"spans": [20.0]}
    assert np.array_equal(back.expected(-3.0), base.expected(-3.0))
    assert json.loads(p.read_text())["format"] == "bridge_modal.baseline"


@pytest.mark.parametrize("content, text", [
    (b"\xff\xfe garbage", "not UTF-8"), (b'{"format": "bridge_modal.baseline", "vers',
                                         "not valid JSON"),
    (b'{"format": "something else"}', "not a bridge_modal baseline"),
    (b'{"format": "bridge_modal.baseline", "version": 1, "baseline": {"model": "mean"}}',
     "modes")])
def test_a_corrupt_baseline_is_an_error_and_left_as_it_is(tmp_path, content, text):
    p = tmp_path / "b.json"
    p.write_bytes(content)
    with pytest.raises(BridgeModalError, match=text):
        load_baseline(p)
    h, level, msg = open_health(HealthSettings(baseline_file=str(p), modes=3,
                                               training_windows=50), BaselineStore(p))
    assert level == "ERROR" and str(p) in msg and h.state == "NO_BASELINE"
    assert p.read_bytes() == content


def test_a_baseline_for_another_bridge_is_refused(tmp_path):
    t, F, T, *_ = thermal_data()
    p = tmp_path / "b.json"
    write_baseline(p, fit_baseline(TrainingSet.of(t, F, T), bridge={
        "spans": [20.0], "flexural_rigidity": [1e9], "mass_per_length": [1e3]}))
    mine = {"spans": [25.0], "flexural_rigidity": [1e9], "mass_per_length": [1e3]}
    h, level, msg = open_health(HealthSettings(baseline_file=str(p), modes=3, bridge=mine),
                                BaselineStore(p))
    assert level == "ERROR" and "another bridge" in msg and "spans" in msg


def test_training_resumes_after_a_restart(tmp_path):
    t, F, T, *_ = thermal_data(n=60)
    store = BaselineStore(tmp_path / "b.json")
    s = HealthSettings(baseline_file=str(store.path), modes=3)
    h, *_ = open_health(s, store)
    h.start_training()
    for i in range(30):
        h.assess(t[i], F[i], WindowTemperature(T[i], 1))
    h2, level, msg = open_health(s, store)       # the node restarted mid-training
    assert h2.state == "TRAINING" and "resumed with 30 windows" in msg
    assert np.allclose(h2.training_set().frequency_hz, F[:30])


# --- real data: the mast -------------------------------------------------------------------
@pytest.fixture(scope="module")
def mast():
    return load_csv(MAST / "modal_120min.csv", temperature_path=MAST / "temperature_120min.csv")


def test_mast_modes_are_tracked_and_the_2_05_hz_slope_reproduced(mast):
    # Oracle: the data's README (measured independently): clusters near 0.35, 0.62, 1.31, 2.05
    # and 3.3 Hz; near 2.05 Hz 74 windows, 8.4 mHz, correlation −0.64, −1.1 mHz/°C.
    refs = np.array(mast.references_hz)
    for f in (0.35, 0.62, 1.31, 2.05, 3.3):
        assert np.min(np.abs(refs / f - 1)) < 0.02
    k = int(np.argmin(np.abs(refs - 2.05)))
    f, T = mast.frequency_hz[:, k], mast.temperature_c
    ok = np.isfinite(f) & np.isfinite(T)
    assert abs(ok.sum() - 74) <= 4
    assert np.std(f[ok]) == pytest.approx(8.4e-3, rel=0.1)
    assert np.corrcoef(f[ok], T[ok])[0, 1] == pytest.approx(-0.64, abs=0.05)
    base = fit_baseline(TrainingSet.of(mast.t_s, mast.frequency_hz, T), "temperature")
    assert math.isnan(base.knot_c)              # a summer: no frost, no hinge
    assert base.coefficients[k, 1] == pytest.approx(-1.1e-3, rel=0.15)
    assert base.cv_rms_hz[k] < 0.85 * base.raw_std_hz[k]


# --- the CLI -------------------------------------------------------------------------------
def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "bridge_modal", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd or ROOT)


def test_cli_fits_on_one_part_and_checks_the_rest(tmp_path):
    out, chart, csv_out = tmp_path / "mast.json", tmp_path / "c.png", tmp_path / "c.csv"
    m, temp = MAST / "modal_120min.csv", MAST / "temperature_120min.csv"
    r = _cli("baseline", "fit", m, "--temperature", temp, "--until", "2026-06-12", "--out", out)
    assert r.returncode == 0, r.stderr
    assert "temperature model" in r.stdout and out.exists()
    r = _cli("baseline", "check", out, m, "--temperature", temp, "--from", "2026-06-12",
             "--chart", chart, "--csv", csv_out, "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout.splitlines()[-1])
    assert doc["windows"] == 116 and doc["assessed"] > 90
    assert chart.stat().st_size > 10_000 and chart.read_bytes()[:4] == b"\x89PNG"
    lines = csv_out.read_text().splitlines()
    assert len(lines) == 117 and "t2_limit" in lines[0]
    # Never over an existing file.
    before = out.read_bytes()
    r = _cli("baseline", "fit", m, "--temperature", temp, "--out", out)
    assert r.returncode == 2 and "--replace" in r.stderr and out.read_bytes() == before


@pytest.mark.parametrize("args, text", [
    (["check", "missing.json", "x.csv"], "no such file"),
    (["fit", "nope.csv", "--out", "o.json"], "nope.csv"),
    (["fit", "nope.mcap", "--out", "o.json"], "--config"),
    (["fit", "--modes-near", "a,b", "x.csv", "--out", "o.json"], "--modes-near")])
def test_cli_bad_input_is_one_line(tmp_path, args, text):
    r = _cli("baseline", *args, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and text in r.stderr and "Traceback" not in r.stderr


# --- bags: the replay reads temperatures, the CLI trains on a bag ---------------------------
def _bag_with_temperatures(path, days: int, shift_from: int | None = None):
    """An empty deck (one layout), then one identified window a day with the deck's
    temperature: healthy frequencies −0.1 %/°C about 10 °C, mode 1 2 % low from
    ``shift_from`` on. Returns the bare frequencies (the core solver's)."""
    from bridge_modal import solve
    from bridge_modal.core.model import Bridge, Scenario
    from bridge_modal.io.bag import QoS, BagWriter
    from bridge_modal.io.identified import identified_statuses
    from bridge_modal.oma import IdentifiedMode
    bare = solve(Scenario(Bridge((20.0, 20.0), 7.8329e10, 2.0e4)), modes=3).frequencies_hz
    rng = np.random.default_rng(5)
    t0 = 1_780_300_800 * 10**9
    day = 86400 * 10**9

    def stamp(t):
        return {"sec": t // 10**9, "nanosec": t % 10**9}
    with BagWriter(path) as w:
        w.add_topic("/traffic/vehicle_positions", "sensor_msgs/msg/JointState", QoS())
        w.add_topic("/modal/identified_modes", "diagnostic_msgs/msg/DiagnosticArray", QoS())
        w.add_topic("/environment/temperature", "sensor_msgs/msg/Temperature", QoS())
        w.write("/traffic/vehicle_positions", {"header": {"stamp": stamp(t0), "frame_id": ""},
                "name": [], "position": [], "velocity": [], "effort": []}, t0)
        for d in range(days):
            a, b = t0 + d * day + 10**9, t0 + d * day + 601 * 10**9
            T = 8.0 + 10.0 * math.sin(d / 9.0) + rng.normal(0, 1.0)
            w.write("/environment/temperature", {
                "header": {"stamp": stamp(a + 300 * 10**9), "frame_id": "deck"},
                "temperature": T, "variance": 0.0}, a + 300 * 10**9)
            f = bare * (1 - 1e-3 * (T - 10.0)) * (1 + rng.normal(0, 5e-4, 3))
            if shift_from is not None and d >= shift_from:
                f[0] *= 0.98
            modes = [IdentifiedMode(float(x), 1e-3, 0.01, math.nan, 0.99, (1.0,), 10)
                     for x in f]
            w.write("/modal/identified_modes", {
                "header": {"stamp": stamp(b), "frame_id": ""},
                "status": identified_statuses("/id", a, b, modes, ["a"], 50.0)}, b + 1)
    return bare


def test_a_baseline_fitted_from_a_bag_judges_the_replay_of_another(tmp_path):
    import yaml
    from bridge_modal.workflows.node_config import load_monitor_settings
    from bridge_modal.replay import replay
    train, test = tmp_path / "train.mcap", tmp_path / "test.mcap"
    bare = _bag_with_temperatures(train, 60)
    _bag_with_temperatures(test, 20, shift_from=12)
    cfg = yaml.safe_load((ROOT / "config" / "two_span_paper.yaml").read_text())
    params = cfg["/**"]["ros__parameters"]
    params["vehicle_classes_file"] = str(ROOT / "config" / "vehicle_classes.yaml")
    params["baseline_file"] = str(tmp_path / "b.json")
    (tmp_path / "node.yaml").write_text(yaml.safe_dump(cfg))
    r = _cli("baseline", "fit", train, "--config", tmp_path / "node.yaml", "--out",
             tmp_path / "b.json")
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "b.json").read_text())["baseline"]
    # The bag carried the truth: −0.1 %/°C of each bare frequency; the bridge is recorded.
    assert np.allclose([c[1] for c in doc["coefficients"]], -1e-3 * bare, rtol=0.1)
    assert doc["bridge"]["spans"] == [20.0, 20.0]
    res = replay(test, load_monitor_settings(tmp_path / "node.yaml"))
    levels = [a.level for a in res.assessments]
    assert len(levels) == 20
    assert "ERROR" not in levels[:12] and levels[13:] == ["ERROR"] * 7
    assert all(a.mode_levels[0] == "ERROR" for a in res.assessments[13:])
    assert all(-10.0 < a.temperature_c < 25.0 for a in res.assessments)


# --- tracking that survives change: references from training, stored, lost modes --------------
TRUTH_HZ = (1.0, 2.0, 3.3)


def _slot_csv(path, n=300, damage_from=200, drop=0.06, miss=0.1, seed=3):
    """Untracked windows of three modes (``TRUTH_HZ`` at 10 °C, −0.1 %/°C, 0.1 % scatter) in
    shuffled slots, each missed with probability ``miss``, plus a spurious pole now and then;
    from window ``damage_from`` mode 2 is ``drop`` (relative) lower."""
    rng = np.random.default_rng(seed)
    with open(path, "w") as fh:
        fh.write("t_s,temperature_c," + ",".join(f"slot{k}_frequency_hz" for k in range(4))
                 + "\n")
        for i in range(n):
            T = 10.0 + 8.0 * math.sin(i / 20.0)
            f = np.array(TRUTH_HZ) * (1 - 1e-3 * (T - 10.0)) * (1 + rng.normal(0, 1e-3, 3))
            if i >= damage_from:
                f[1] *= 1 - drop
            poles = [x for x in f if rng.random() > miss]
            if rng.random() < 0.2:
                poles.append(rng.uniform(0.5, 4.0))
            rng.shuffle(poles)
            cells = [f"{x:.6f}" for x in poles] + [""] * (4 - len(poles))
            fh.write(f"{i * HOUR:.0f},{T:.3f}," + ",".join(cells) + "\n")


def test_slot_references_come_from_the_training_period_and_are_stored(tmp_path):
    csv_in, out = tmp_path / "slots.csv", tmp_path / "b.json"
    _slot_csv(csv_in)
    # The whole file holds four frequent modes (mode 2 before and after the damage) ...
    whole = load_csv(csv_in)
    assert len(whole.references_hz) == 4
    # ... the training period the three of the truth.
    r = _cli("baseline", "fit", csv_in, "--until", str(200 * HOUR), "--out", out)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())["baseline"]
    assert doc["modes"] == [1, 2, 3] and doc["training_windows"] == 200
    assert np.allclose(doc["tracking"]["references_hz"], TRUTH_HZ, rtol=3e-3)
    assert doc["tracking"]["match_percent"] == 3.0
    # Each mode was missed in about a tenth of the windows (the generator's rate).
    assert all(150 <= k <= 200 for k in doc["found"])


def test_check_tracks_as_the_fit_did_and_a_lost_mode_is_a_change(tmp_path):
    csv_in, out = tmp_path / "slots.csv", tmp_path / "b.json"
    _slot_csv(csv_in)
    assert _cli("baseline", "fit", csv_in, "--until", str(200 * HOUR),
                "--out", out).returncode == 0
    # Healthy windows not seen by the fit: nothing is lost.
    healthy = tmp_path / "healthy.csv"
    _slot_csv(healthy, n=200, damage_from=10**6, seed=11)
    r = _cli("baseline", "check", out, healthy, "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["lost_modes"] == [] and doc["lost_windows"] == 0
    # After the damage mode 2 sits 6 % low: outside the stored 3 % band it is never matched,
    # while modes 1 and 3 are: it is reported lost, an alarm, not silence.
    r = _cli("baseline", "check", out, csv_in, "--from", str(200 * HOUR))
    assert r.returncode == 0, r.stderr
    line = next(x for x in r.stdout.splitlines() if x.startswith("tracked modes"))
    assert "(the baseline's)" in line and line.endswith("matched within 3 %")
    assert np.allclose([float(x) for x in line.split(": ")[1].split(";")[0].split(", ")],
                       TRUTH_HZ, rtol=5e-3)
    assert "modes lost" in r.stdout and ": 2 — in" in r.stdout
    r = _cli("baseline", "check", out, csv_in, "--from", str(200 * HOUR), "--json")
    doc = json.loads(r.stdout)
    assert doc["lost_modes"] == [2] and doc["lost_windows"] >= 80 and doc["alarm_windows"] >= 80
    # A wider band, given on the check, tracks it: it is then judged (far off), not lost.
    r = _cli("baseline", "check", out, csv_in, "--from", str(200 * HOUR), "--match-band", "10",
             "--json")
    doc = json.loads(r.stdout)
    assert doc["lost_modes"] == [] and doc["alarm_windows"] >= 90


def test_a_mode_often_missed_in_training_is_not_lost_at_the_stated_rate():
    # Mode 3 is missed at random in 30 % of all windows, healthy throughout: how often a run
    # of misses is called "lost" must stay near the stated rate (oracle: a run of L misses of
    # independent misses with probability 0.3 has probability 0.3^L per window).
    t, F, T, *_ = thermal_data(n=3300, noise=0.002)
    rng = np.random.default_rng(8)
    F[rng.random(F.shape[0]) < 0.3, 2] = np.nan
    base = fit_baseline(TrainingSet.of(t[:300], F[:300], T[:300]))
    h = HealthMonitor(HealthSettings(modes=3, ewma_lambda=0.0), base)
    lost = sum(bool(h.assess(t[i], F[i], WindowTemperature(T[i], 1)).lost)
               for i in range(300, 3300))
    stated = h.limits.rate_per_window
    assert lost / 3000 <= 2.5 * stated
    # A mode always found in training (300 windows) is lost after L windows without it, the
    # fewest with q^L ≤ (r/3m)·q for Laplace's q = 1/302 (module doc of monitoring/health.py).
    base = fit_baseline(TrainingSet.of(*thermal_data(n=300)[:3]))
    h = HealthMonitor(HealthSettings(modes=3, ewma_lambda=0.0), base)
    q = 1 / 302
    L = math.ceil(math.log(h.limits.rate_per_window / 9 * q) / math.log(q))
    assert L == 3
    f = base.expected(10.0)
    f1 = f.copy()
    f1[0] = np.nan
    seen = [h.assess(1e7 + i * HOUR, f1, WindowTemperature(10.0, 1)) for i in range(L)]
    assert all(a.lost == () and a.mode_levels[0] == "STALE" for a in seen[:-1])
    assert seen[-1].lost == (1,) and seen[-1].level == "ERROR"
    assert "mode 1 lost" in seen[-1].message
    # ... a window with no mode at all is a data problem, not evidence against any one mode,
    # and a window that finds it again clears it.
    h = HealthMonitor(HealthSettings(modes=3, ewma_lambda=0.0), base)
    for i in range(L - 1):
        h.assess(1e7 + i * HOUR, f1, WindowTemperature(10.0, 1))
    assert h.assess(2e7, np.full(3, np.nan), WindowTemperature(10.0, 1)).lost == ()
    assert h.assess(2e7 + HOUR, f, WindowTemperature(10.0, 1)).lost == ()
    assert h.assess(2e7 + 2 * HOUR, f1, WindowTemperature(10.0, 1)).lost == ()
    # Runs of misses as long as the training's longest are never called lost.
    t, F, T, *_ = thermal_data(n=300)
    F[100:106, 1] = np.nan
    base = fit_baseline(TrainingSet.of(t, F, T))
    assert base.longest_miss == (0, 6, 0)
    h = HealthMonitor(HealthSettings(modes=3, ewma_lambda=0.0), base)
    f2 = base.expected(10.0)
    f2[1] = np.nan
    runs = [h.assess(3e7 + i * HOUR, f2, WindowTemperature(10.0, 1)).lost for i in range(7)]
    assert runs == [()] * 6 + [(2,)]
