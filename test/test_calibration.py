"""Alarm limits calibrated on the training's own residuals: a known truth that is neither
Gaussian nor independent, what the fit says it can support, windows of a later training
joining the calibration, the intervention that restarts the drift index, and the CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bridge_modal.workflows.baseline_file import BaselineStore, load_baseline, write_baseline
from bridge_modal.monitoring import calibration as cal
from bridge_modal.monitoring.alarms import Limits
from bridge_modal.monitoring.baseline import TrainingSet, baseline_from_dict, fit_baseline
from bridge_modal.monitoring.health import (HealthMonitor, HealthSettings, assess_series,
                                            limits_for, summarise)
from bridge_modal.monitoring.temperature import WindowTemperature

HOUR = 3600.0
BASE = np.array([2.0, 3.1, 5.3])
CLI = Path(sys.executable).parent / "bridge-modal"


def heavy(rng, n, nu=4, phi=0.6, noise=0.003):
    """Frequencies with Student-t(nu) innovations, AR(1) phi and a daily temperature cycle
    (−0.2 %/°C): (t_s, F, T)."""
    t = np.arange(n) * HOUR
    T = 10 + 5 * np.sin(2 * np.pi * t / 86400) + rng.normal(0, 1.0, n)
    e = rng.standard_t(nu, (n, 3)) * math.sqrt((nu - 2) / nu)
    x = np.zeros((n, 3))
    x[0] = e[0]
    for i in range(1, n):
        x[i] = phi * x[i - 1] + math.sqrt(1 - phi ** 2) * e[i]
    return t, BASE * (1 - 0.002 * (T - 10))[:, None] * (1 + noise * x), T


def per_day(rate):
    return HOUR / rate / 86400


def test_calibrated_limits_hold_where_the_gaussian_ones_break():
    # Truth: t(4) tails, AR(1) 0.6. Stated one false alarm per 20 windows, which 4 000 training
    # windows hold. Oracle: the realised rate on fresh healthy windows of the same
    # process (3 000), counted by the monitor itself (HealthMonitor.assess, window by window).
    stated = 0.05
    s = HealthSettings(false_alarm_days=per_day(stated), k=2, n=3, modes=3)
    for seed in range(2):
        rng = np.random.default_rng(seed)
        t, F, T = heavy(rng, 7000)
        b = fit_baseline(TrainingSet.of(t[:4000], F[:4000], T[:4000]))
        lim = limits_for(b, s)
        c = lim.calibration
        # Novelty and per-mode from the windows' own quantiles; the drift index's clusters
        # are long (an EWMA), so it may still be beyond what 4 000 windows hold.
        assert [a.method for a in c.alarms[:2]] == ["empirical"] * 2
        assert 0.5 < c.lag1_correlation < 0.7                 # the truth's 0.6
        res = assess_series(b, s, t[4000:], F[4000:], T[4000:])
        realised = summarise(res).rate_per_window
        assert 0.5 * stated <= realised <= 2.0 * stated, realised
        lo, hi = c.rate_interval_per_window
        assert 0 < lo < hi < 1 and lo < 2 * stated
        # The Gaussian limits on the same windows (the monitor's rule, vector form —
        # checked against assess below): several times the stated rate.
        R = np.array([b.residuals(F[i], T[i]) for i in range(4000, 7000)])
        gauss = Limits.of(HOUR, s.false_alarm_days, 2, 3, 3, min(b.windows))
        sc = cal.scores(b, R, 0.0, 2, 3, 0.1)
        g = np.zeros(3000, bool)
        for M, q in zip(sc.m, (gauss.q_t2, gauss.q_mode, gauss.q_drift)):
            g |= np.nan_to_num(M, nan=-np.inf) > -math.log(q)
        assert g.mean() > 3 * stated


def test_the_vector_rule_is_the_monitors_window_by_window():
    # bench/calibration_study.py counts alarms with calibration.scores; the monitor decides
    # with HealthMonitor.assess. On the same windows they agree exactly.
    rng = np.random.default_rng(7)
    t, F, T = heavy(rng, 1500)
    b = fit_baseline(TrainingSet.of(t[:800], F[:800], T[:800]))
    s = HealthSettings(false_alarm_days=per_day(0.05), k=2, n=3, modes=3)
    lim = limits_for(b, s)
    res = assess_series(b, s, t[800:], F[800:], T[800:])
    monitor = np.array(["ERROR" in (a.level,) + a.mode_levels for a in res])
    R = np.array([b.residuals(F[i], T[i]) for i in range(800, 1500)])
    sc = cal.scores(b, R, lim.calibration.lag1_correlation, 2, 3, 0.1)
    vec = np.zeros(700, bool)
    for M, q in zip(sc.m, (lim.q_t2, lim.q_mode, lim.q_drift)):
        vec |= np.nan_to_num(M, nan=-np.inf) > -math.log(q)
    assert monitor.sum() >= 5 and np.array_equal(monitor, vec)


def test_what_the_training_supports_is_stated_and_follows_its_effective_size():
    # Independent Gaussian windows, no persistence, no drift index: each alarm's statistic is
    # independent from window to window, so the effective windows are the windows (the runs
    # estimator's clusters per exceedance: about 0.9 at the 90 % quantile), and the supported
    # rate is 3 × 8 / n_eff (module doc: eight clusters beyond the limit).
    rng = np.random.default_rng(1)
    n = 900
    F = BASE + rng.normal(0, 0.01, (n, 3))
    b = fit_baseline(TrainingSet.of(np.arange(n) * HOUR, F), "mean")
    s = HealthSettings(false_alarm_days=per_day(0.05), k=1, n=1, ewma_lambda=0.0, modes=3)
    c = limits_for(b, s).calibration
    assert c.alarms[2].effective_windows == 0                  # no drift index: no windows
    for a in c.alarms[:2]:
        assert 0.8 * n <= a.effective_windows <= n
    assert 24 / n <= c.supported_rate_per_window <= 24 / (0.8 * n)
    assert c.supported and c.promise(HOUR).startswith("promise: false alarms at most one per")
    low = limits_for(b, HealthSettings(false_alarm_days=per_day(0.002), k=1, n=1,
                                       ewma_lambda=0.0, modes=3)).calibration
    assert not low.supported and low.supported_rate_per_window == c.supported_rate_per_window
    assert low.promise(HOUR).startswith("promise NOT verified: one per 20.8 days (0.002 per "
                                        "window) is below what the training holds")
    # Gaussian windows judged below what they hold: the fitted tail never lowers the
    # Gaussian limit (κ ≥ 1).
    assert all(a.kappa >= 1.0 for a in low.alarms)


def test_windows_of_a_later_training_join_the_calibration_and_an_intervention_restarts(
        tmp_path):
    rng = np.random.default_rng(3)
    t, F, T = heavy(rng, 2100)
    b = fit_baseline(TrainingSet.of(t[:300], F[:300], T[:300]))
    store = BaselineStore(tmp_path / "b.json")
    s = HealthSettings(baseline_file=str(store.path), false_alarm_days=per_day(0.02), modes=3)
    h = HealthMonitor(s, b, store)
    before = h.limits.calibration
    assert before.windows == 300 and not before.supported
    h.start_training()
    for i in range(300, 1800):
        h.assess(t[i], F[i], WindowTemperature(T[i], 1))
    after = h.limits.calibration
    # Recalibrated every 10 windows or 5 %: the last at or before window 1 500 of the segment.
    assert 1300 <= after.windows - 300 <= 1500 and "later training" in after.source
    assert after.supported_rate_per_window < before.supported_rate_per_window / 3
    assert store.training_path.exists()
    # A persistent 2 % drop: the drift index alarms; an intervention restarts it and the
    # training; the unfinished training's log is set aside, not deleted.
    for i in range(1800, 1830):
        a = h.assess(t[i], F[i] * 0.98, WindowTemperature(T[i], 1))
    assert a.level == "ERROR" and a.drift > a.drift_limit
    text = h.intervention(t[1830])
    assert "drift index and persistence reset" in text and "1530 windows" in text
    assert h.state == "TRAINING" and h.training == []
    assert not store.training_path.exists()
    assert len(list(tmp_path.glob("b.json.training.set-aside-*.jsonl"))) == 1
    a = h.assess(t[1831], F[1831], WindowTemperature(T[1831], 1))
    # The running mean starts from zero: one healthy window is λ r, far below the limit.
    assert a.drift < 0.1 * a.drift_limit and a.level in ("OK", "WARN")


def test_a_baseline_without_calibration_windows_is_flagged_on_its_status(tmp_path):
    rng = np.random.default_rng(4)
    t, F, T = heavy(rng, 400)
    b = fit_baseline(TrainingSet.of(t, F, T))
    d = b.to_dict()
    assert len(d["cv_residuals_hz"]) == 400
    del d["cv_t_s"], d["cv_residuals_hz"]                 # a file from before calibration
    old = baseline_from_dict(d)
    h = HealthMonitor(HealthSettings(modes=3), old)
    st = h.status("/m", h.assess(t[-1] + HOUR, F[-1], WindowTemperature(T[-1], 1)))
    values = {v["key"]: v["value"] for v in st["values"]}
    assert "fitted before calibration: fit it again" in st["message"]
    assert values["promise"].startswith("promise NOT verified") and \
        values["supported_rate_per_window"] == ""
    # A calibrated one round-trips through its file with its windows.
    write_baseline(tmp_path / "c.json", b)
    back = load_baseline(tmp_path / "c.json")
    assert np.array_equal(np.isnan(back.cv_residuals_hz), np.isnan(b.cv_residuals_hz))
    assert np.allclose(np.nan_to_num(back.cv_residuals_hz), np.nan_to_num(b.cv_residuals_hz))


def _csv(path, t, F, T):
    with open(path, "w") as fh:
        fh.write("t_s,frequency_hz_1,frequency_hz_2,frequency_hz_3,temperature_c\n")
        for i in range(t.size):
            fh.write(f"{t[i]:.0f},{F[i, 0]:.6f},{F[i, 1]:.6f},{F[i, 2]:.6f},{T[i]:.3f}\n")


def test_cli_fit_states_the_supported_rate_and_can_refuse(tmp_path):
    rng = np.random.default_rng(5)
    t, F, T = heavy(rng, 1200)
    _csv(tmp_path / "w.csv", t, F, T)
    days = per_day(0.002)
    r = subprocess.run([str(CLI), "baseline", "fit", str(tmp_path / "w.csv"), "--until",
                        "720000", "--out", str(tmp_path / "b.json"), "--false-alarm-days",
                        f"{days}", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["stated_rate_per_window"] == pytest.approx(0.002)
    lo, hi = doc["rate_interval_per_window"]
    assert 0 <= lo <= hi <= 1 and doc["supported_rate_per_window"] > 0.002
    assert doc["supported"] is False and doc["promise"].startswith("promise NOT verified")
    r = subprocess.run([str(CLI), "baseline", "fit", str(tmp_path / "w.csv"), "--until",
                        "720000", "--out", str(tmp_path / "c.json"), "--false-alarm-days",
                        f"{days}", "--refuse-unsupported"], capture_output=True, text=True)
    assert r.returncode == 2 and not (tmp_path / "c.json").exists()
    assert r.stderr.count("\n") == 1 and "below what the training holds" in r.stderr
    # The check says the same promise, and restarts the drift index at an intervention.
    r = subprocess.run([str(CLI), "baseline", "check", str(tmp_path / "b.json"),
                        str(tmp_path / "w.csv"), "--from", "720000", "--intervention",
                        "1000000", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["interventions_s"] == [1000000.0] and doc["promise"].startswith("promise")
    assert doc["supported_rate_per_window"] > doc["stated_rate_per_window"]


def test_the_readme_states_the_promise_in_the_statuss_words():
    # The README quotes both forms of Calibration.promise with placeholders.
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    c = cal.Calibration(0.002, 0.01, (0.0, 0.02), 500, 0.3, ())
    ok = cal.Calibration(0.02, 0.01, (0.01, 0.03), 500, 0.3, ())
    flat = " ".join(readme.split())
    cases = ((ok.promise(HOUR), "promise: false alarms at most one per",
              ("on healthy windows like the training's; the training holds rates down to",
               "calibration windows:", "per window (90 %)")),
             (c.promise(HOUR), "promise NOT verified: one per",
              ("is below what the training holds", "limits extrapolated from its tail",
               "calibration windows:")))
    for text, head, parts in cases:
        assert text.startswith(head) and head in flat
        for part in parts:
            assert part in text and part in flat


def test_a_training_resumed_after_a_restart_calibrates_as_before(tmp_path):
    # The later windows' calibration lives in the training log: a node restarted mid-segment
    # has the same limits as the one that ran on.
    from bridge_modal.monitoring.health import open_health
    rng = np.random.default_rng(8)
    t, F, T = heavy(rng, 900)
    b = fit_baseline(TrainingSet.of(t[:300], F[:300], T[:300]))
    store = BaselineStore(tmp_path / "b.json")
    write_baseline(store.path, b)
    s = HealthSettings(baseline_file=str(store.path), false_alarm_days=per_day(0.02), modes=3)
    h, *_ = open_health(s, store)
    h.start_training()
    for i in range(300, 900):
        h.assess(t[i], F[i], WindowTemperature(T[i], 1))
    h._recalibrate()
    again, *_ = open_health(s, store)
    assert again.state == "TRAINING" and len(again.training) == 600
    assert again.limits.calibration.windows == h.limits.calibration.windows == 900
    assert again.limits.q_t2 == pytest.approx(h.limits.q_t2)
    assert again.limits.q_mode == pytest.approx(h.limits.q_mode)


def test_the_between_session_variance_is_what_the_sessions_were_given():
    # 40 recordings of 20 windows, an hour apart: each sits off by its own offset
    # (σ_b = 2 mHz), its windows scatter by 3 mHz about it. The between-session variance is
    # σ_b² (the generating process is the oracle), not σ_b² + σ_w²/20; one session, or none
    # offset, gives zero.
    from bridge_modal.monitoring.calibration import between_sessions_variance
    rng = np.random.default_rng(21)
    period = 600.0
    t = np.concatenate([r * 86400.0 + period * np.arange(20) for r in range(40)])
    offsets = np.repeat(rng.normal(0, 2e-3, (40, 2)), 20, axis=0)
    R = offsets + rng.normal(0, 3e-3, (t.size, 2))
    var, sessions = between_sessions_variance(t, R, period)
    assert sessions == 40
    assert np.sqrt(var) == pytest.approx([2e-3, 2e-3], rel=0.3)
    var, sessions = between_sessions_variance(t[:20], R[:20], period)
    assert sessions == 1 and np.all(var == 0)
    var, _ = between_sessions_variance(t, R - offsets, period)
    assert np.all(np.sqrt(var) < 0.8e-3)
