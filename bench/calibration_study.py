"""Study: do the alarm limits keep their promise on residuals that are neither Gaussian nor
independent — and does the fit say when they cannot?

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/calibration_study.py [--seeds 12]

A known truth: three modes, hourly windows, a slow (20-day) and a daily temperature cycle
(−0.2 %/°C), residual noise with Student-t(4) innovations and AR(1) correlation 0.6 from
window to window (plus a shared part across modes). Per seed a temperature baseline is
fitted on the first ``train`` windows and judged on 10 000 fresh healthy windows of the same
process. Side by side in the same run:

* **Gaussian** — the limits before calibration: F / t / χ² quantiles, independent windows,
  binomial persistence;
* **calibrated** — ``monitoring.calibration``: conformal quantiles of the alarm statistics on
  the cross-validated training residuals where the training holds the share, a generalised
  Pareto tail (never below the Gaussian limit) where it does not, the drift index's variance
  from the residuals' lag-1 correlation.

Reported: the realised rate / stated rate across seeds (median, range, share of seeds within
0.5–2×), the supported rate the fit reports, and the truth's supported rate — the smallest
stated rate on the grid at which 90 % of the seeds' calibrated limits realise 0.5–2× of it.
Then the online part (windows judged during a later training segment join the calibration)
and a detection check (a persistent 0.3 % and 0.5 % shift of every mode: delay to the first
alarm). The realised rates are counted with the monitor's own decision rule in vector form
(``calibration.scores``: a window is in alarm when an alarm statistic passes its limit);
``test/test_calibration.py`` checks that rule against ``HealthMonitor.assess`` window by
window.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal.monitoring import calibration as cal  # noqa: E402
from bridge_modal.monitoring.alarms import Limits  # noqa: E402
from bridge_modal.monitoring.baseline import TrainingSet, fit_baseline  # noqa: E402
from bridge_modal.monitoring.health import HealthSettings, limits_for  # noqa: E402

HOUR = 3600.0
BASE_HZ = np.array([2.0, 3.1, 5.3])
NOISE = 0.003                 # residual σ, fraction of f
NU, PHI = 4, 0.6
#: The slow temperature cycle (days): short enough that a training of 500 hourly windows sees
#: its whole range — the promise is for windows like the training's; a test far outside the
#: training's temperatures measures the model's extrapolation, not the limits.
SEASON_DAYS = 20


def process(rng: np.random.Generator, n: int, t0: float = 0.0):
    """(t_s, frequency_hz (n, 3), temperature_c) of the known truth (module doc)."""
    t = t0 + np.arange(n) * HOUR
    T = 10 + 8 * np.sin(2 * np.pi * t / (SEASON_DAYS * 86400)) \
        + 5 * np.sin(2 * np.pi * t / 86400) \
        + rng.normal(0, 1.0, n)
    e = rng.standard_t(NU, (n, 4)) * math.sqrt((NU - 2) / NU)
    e = 0.8 * e[:, :3] + 0.6 * e[:, 3:]               # a shared part across the modes
    x = np.zeros((n, 3))
    x[0] = e[0]
    for i in range(1, n):
        x[i] = PHI * x[i - 1] + math.sqrt(1 - PHI ** 2) * e[i]
    F = BASE_HZ * (1 - 0.002 * (T - 10))[:, None] * (1 + NOISE * x)
    return t, F, T


def settings(stated: float) -> HealthSettings:
    return HealthSettings(false_alarm_days=HOUR / stated / 86400, k=2, n=3, modes=3)


def alarm_share(b, R: np.ndarray, lim: Limits, rho: float, s: HealthSettings) -> np.ndarray:
    """Per window, in alarm under ``lim`` (the monitor's rule, vector form)."""
    sc = cal.scores(b, R, rho, s.k, s.n, s.ewma_lambda)
    out = np.zeros(R.shape[0], bool)
    for M, q in zip(sc.m, (lim.q_t2, lim.q_mode, lim.q_drift)):
        out |= np.nan_to_num(M, nan=-np.inf) > -math.log(q)
    return out


def residuals(b, t, F, T) -> np.ndarray:
    return np.array([b.residuals(F[i], T[i]) for i in range(t.size)])


def one(seed: int, train: int, rates, test_n: int = 10_000):
    rng = np.random.default_rng(seed)
    t, F, T = process(rng, train + test_n)
    b = fit_baseline(TrainingSet.of(t[:train], F[:train], T[:train]))
    R = residuals(b, t[train:], F[train:], T[train:])
    out = []
    for r in rates:
        s = settings(r)
        lim = limits_for(b, s)
        gauss = Limits.of(HOUR, s.false_alarm_days, s.k, s.n, 3, min(b.windows))
        c = lim.calibration
        real_c = alarm_share(b, R, lim, c.lag1_correlation, s).mean()
        real_g = alarm_share(b, R, gauss, 0.0, s).mean()
        out.append((r, real_g / r, real_c / r, c.supported_rate_per_window,
                    c.rate_interval_per_window, real_c,
                    "/".join(a.method[:3] for a in c.alarms)))
    return out


def table(seeds: int) -> None:
    rates = (0.05, 0.02, 0.01, 0.005, 0.002)
    print(f"truth: Student-t({NU}) innovations, AR(1) {PHI}, seasonal + daily temperature; "
          f"{seeds} seeds, 10 000 healthy test windows each; 2 of 3 persistence, λ = 0.1\n")
    print(f"{'train':>6} {'stated':>7} | {'Gaussian: realised/stated':>26} | "
          f"{'calibrated: realised/stated':>28} {'0.5–2×':>7} | {'supported (median)':>18} "
          f"{'in interval':>11}  methods")
    for train in (500, 3000):
        rows = [one(sd, train, rates) for sd in range(seeds)]
        truth = None
        for i, r in enumerate(rates):
            g = np.array([row[i][1] for row in rows])
            c = np.array([row[i][2] for row in rows])
            sup = np.median([row[i][3] for row in rows])
            inside = np.mean([(row[i][4][0] <= row[i][5] <= row[i][4][1]) for row in rows])
            within = np.mean((c >= 0.5) & (c <= 2.0))
            if within >= 0.9:
                truth = r
            print(f"{train:>6} {r:>7.3g} | {np.median(g):>8.2f} ({g.min():.2f}…{g.max():.2f})"
                  f"{'':>6} | {np.median(c):>8.2f} ({c.min():.2f}…{c.max():.2f}){'':>7}"
                  f" {within:>6.0%} | {sup:>18.3g} {inside:>10.0%}  {rows[0][i][6]}")
        print(f"{'':>6} truth's supported rate (smallest on the grid with 90 % of seeds "
              f"within 0.5–2×): {truth if truth is not None else '> 0.05'}\n")


def online(seeds: int) -> None:
    print("online: a baseline fitted on 300 windows, then a training segment; windows judged "
          "during it join the calibration (stated 0.01 per window)")
    print(f"{'segment windows':>16} | {'realised/stated (median, range)':>32} | "
          f"{'supported':>9} | methods")
    s = settings(0.01)
    for later in (0, 1000, 3000, 10_000):
        ratios, sups = [], []
        for sd in range(seeds):
            rng = np.random.default_rng(100 + sd)
            t, F, T = process(rng, 300 + later + 10_000)
            b = fit_baseline(TrainingSet.of(t[:300], F[:300], T[:300]))
            Rl = residuals(b, t[300:300 + later], F[300:300 + later], T[300:300 + later])
            lim = limits_for(b, s, t[300:300 + later], Rl)
            R = residuals(b, t[300 + later:], F[300 + later:], T[300 + later:])
            c = lim.calibration
            ratios.append(alarm_share(b, R, lim, c.lag1_correlation, s).mean() / 0.01)
            sups.append(c.supported_rate_per_window)
        r = np.array(ratios)
        print(f"{later:>16} | {np.median(r):>12.2f} ({r.min():.2f}…{r.max():.2f}){'':>8} | "
              f"{np.median(sups):>9.3g} | {'/'.join(a.method[:3] for a in c.alarms)}")
    print()


def detection(seeds: int) -> None:
    print("detection: every mode shifted down by a constant share from window 0 of the test "
          "(stated 0.005 per window, trained on 3000); windows to the first alarm, and on the "
          "same windows unshifted (a false alarm)")
    print(f"{'shift':>6} | {'Gaussian: shifted':>20} {'healthy':>14} | "
          f"{'calibrated: shifted':>20} {'healthy':>14}   (median, range)")
    s = settings(0.005)

    def first(a):
        i = np.flatnonzero(a)
        return int(i[0]) + 1 if i.size else math.inf

    def fmt(d):
        d = np.array(d, float)
        return f"{np.median(d):.0f} ({d.min():.0f}…{d.max():.0f})"
    for shift in (0.003, 0.005):
        dg, hg, dc, hc = [], [], [], []
        for sd in range(seeds):
            rng = np.random.default_rng(200 + sd)
            t, F, T = process(rng, 3000 + 2000)
            b = fit_baseline(TrainingSet.of(t[:3000], F[:3000], T[:3000]))
            R = residuals(b, t[3000:], F[3000:], T[3000:])
            Rd = residuals(b, t[3000:], F[3000:] * (1 - shift), T[3000:])
            lim = limits_for(b, s)
            gauss = Limits.of(HOUR, s.false_alarm_days, s.k, s.n, 3, min(b.windows))
            rho = lim.calibration.lag1_correlation
            dg.append(first(alarm_share(b, Rd, gauss, 0.0, s)))
            hg.append(first(alarm_share(b, R, gauss, 0.0, s)))
            dc.append(first(alarm_share(b, Rd, lim, rho, s)))
            hc.append(first(alarm_share(b, R, lim, rho, s)))
        print(f"{shift:>6.1%} | {fmt(dg):>20} {fmt(hg):>14} | {fmt(dc):>20} {fmt(hc):>14}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=12)
    a = ap.parse_args()
    table(a.seeds)
    online(max(4, a.seeds // 2))
    detection(max(4, a.seeds // 2))


if __name__ == "__main__":
    main()
