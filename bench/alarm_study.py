"""Study: alarms with a stated false-alarm rate, on real data (the guyed mast) and on a
simulated year of the twin — checked on data the baseline was not fitted on.

    .venv/bin/python bench/alarm_study.py [--year docs/data/twin_year.csv] [--png-dir docs/images]

**Mast** (``docs/data/mast``, a copy of ``../shared/data/mast``: SSI frequencies of 2-hour
windows in untracked slots, and temperatures): modes tracked across windows (``oma.tracking``),
baselines fitted on the windows before 2026-06-12 and checked on the rest, for the temperature
model, the factor model (no temperature) and no compensation.

**Twin year** (``bench/twin_year.py`` writes the CSV: one 10-minute window a day, temperature
−8…32 °C with frost, random traffic; a damaged run with the middle span's EI 2 % low from day
250). Three monitors side by side, each fitted on days 0–149 of the healthy year:

* no compensation — the identified frequencies, mean model;
* traffic only — identified × bare ÷ the window's prediction weighted by the response energy
  (as the identifier's excitation profile makes it), mean model; also with the plain time
  mean, to show what the weighting is worth;
* traffic + temperature — the same, temperature model (and, for sites without temperature,
  the factor model).

Stated rate: one false alarm per 30 days, 2-of-3 persistence. Reported: the spread of each
mode before and after compensation, the false alarms on healthy days 150–364, the detection
delay after day 250.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal.workflows.windows_table import load_csv, parse_time  # noqa: E402
from bridge_modal.monitoring.baseline import TrainingSet, fit_baseline  # noqa: E402
from bridge_modal.monitoring.health import (HealthSettings, assess_series, limits_for,  # noqa
                                            summarise)
from bridge_modal.report import plot_control_chart  # noqa: E402

MAST = ROOT / "docs" / "data" / "mast"
DAY = 86400.0
FALSE_ALARM_DAYS, K, N = 30.0, 2, 3


def monitor(train_t, train_F, train_T, t, F, T, model: str, factors: int = 1):
    """Fit on the training windows, assess the others: (baseline, assessments, limits)."""
    b = fit_baseline(TrainingSet.of(train_t, train_F, train_T), model, factors=factors)
    s = HealthSettings(model=model, factors=factors, false_alarm_days=FALSE_ALARM_DAYS, k=K,
                       n=N, modes=F.shape[1])
    return b, assess_series(b, s, t, F, T), limits_for(b, s)


def mast_study(png_dir: Path) -> None:
    split = parse_time("2026-06-12T00:00:00Z", "split")
    # The modes are the ones the training period holds, as `baseline fit --until` finds them.
    table = load_csv(MAST / "modal_120min.csv", temperature_path=MAST / "temperature_120min.csv",
                     reference_range_s=(-float("inf"), split))
    tr, te = table.between(end_s=split), table.between(start_s=split)
    print(f"mast: {table.t_s.size} windows of 2 h, modes tracked at "
          + ", ".join(f"{r:.3f}" for r in table.references_hz) + " Hz")
    print(f"training {tr.t_s.size} windows (to 2026-06-12), checked on {te.t_s.size} "
          f"({(te.t_s[-1] - te.t_s[0]) / DAY:.1f} days); stated: one false alarm per "
          f"{FALSE_ALARM_DAYS:g} days, {K} of {N}")
    print(f"\n{'mode (Hz)':>10} {'found':>6} {'raw std':>8} {'resid.':>7} {'slope':>12} "
          f"{'corr. T':>8}   (std and residual in mHz, cross-validated; slope mHz/°C)")
    bT, resT, limT = monitor(tr.t_s, tr.frequency_hz, tr.temperature_c, te.t_s,
                             te.frequency_hz, te.temperature_c, "temperature")
    for j, r in enumerate(table.references_hz):
        f, T = table.frequency_hz[:, j], table.temperature_c
        ok = np.isfinite(f) & np.isfinite(T)
        c = np.corrcoef(f[ok], T[ok])[0, 1]
        print(f"{r:>10.3f} {int(ok.sum()):>6} {bT.raw_std_hz[j] * 1e3:>8.2f} "
              f"{bT.cv_rms_hz[j] * 1e3:>7.2f} {bT.coefficients[j, 1] * 1e3:>12.3f} {c:>8.2f}")
    print(f"\n{'monitor':>22} {'assessed':>9} {'beyond':>7} {'in alarm':>9} {'episodes':>9} "
          f"{'rate/window':>12} {'stated':>8}")
    for name, model in (("temperature model", "temperature"), ("factor model (no T)", "factor"),
                        ("no compensation", "mean")):
        T_tr = tr.temperature_c if model == "temperature" else np.full(tr.t_s.size, np.nan)
        b, res, lim = monitor(tr.t_s, tr.frequency_hz, T_tr, te.t_s, te.frequency_hz,
                              te.temperature_c, model)
        s = summarise(res, lim.rate_per_window)
        print(f"{name:>22} {s.assessed:>9} {s.exceeded:>7} {s.alarm_windows:>9} "
              f"{s.episodes:>9} {s.rate_per_window:>12.4f} {lim.rate_per_window:>8.4f}")
        print(f"{'':>22} {lim.calibration.promise(b.window_period_s)}")
        if model == "temperature":
            plot_control_chart(res, b, png_dir / "mast_control_chart.png",
                               title="guyed mast, 2-h windows after 2026-06-12 against a "
                                     "temperature baseline fitted before")


def load_year(path: Path) -> dict[str, dict[str, np.ndarray]]:
    runs: dict[str, list[dict]] = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            runs.setdefault(row["run"], []).append(row)
    out = {}
    for name, rows in runs.items():
        def col(prefix):
            return np.array([[float(r[f"{prefix}_{k}"]) for k in range(1, 5)] for r in rows])
        out[name] = {"day": np.array([int(r["day"]) for r in rows]),
                     "T": np.array([float(r["temperature_c"]) for r in rows]),
                     "ident": col("identified_hz"), "pred_time": col("predicted_hz"),
                     "pred": col("predicted_weighted_hz"), "bare": col("bare_hz")}
    return out


def year_study(path: Path, png_dir: Path, train_days: int = 150, damage_day: int = 250,
               period_s: float = DAY, what: str = "twin year",
               chart: str | None = "twin_year_control_chart.png") -> None:
    """The twin's monitors side by side on ``path`` (``bench/twin_year.py``'s CSV): windows
    ``period_s`` apart (its ``day`` column counts them), trained on the first ``train_days``,
    the damage from window ``damage_day``."""
    runs = load_year(path)
    h, d = runs["healthy"], runs["damaged"]
    # The damaged run: the healthy year up to damage_day, then the damaged windows.
    pre = h["day"] < damage_day
    dm = {k: np.concatenate([h[k][pre], d[k]]) for k in h}
    unit = "day" if period_s == DAY else f"window of {period_s / 60:g} min"
    print(f"\n{what} ({path.name}): {h['day'].size} healthy windows (one a {unit}), damaged "
          f"run from window {damage_day} ({d['day'].size} windows); trained on windows "
          f"0–{train_days - 1}; temperature {h['T'].min():.1f}…{h['T'].max():.1f} °C")
    feats = {"no compensation": lambda r: r["ident"],
             "traffic (time mean)": lambda r: r["ident"] * r["bare"] / r["pred_time"],
             "traffic only": lambda r: r["ident"] * r["bare"] / r["pred"],
             "traffic + temperature": lambda r: r["ident"] * r["bare"] / r["pred"],
             "traffic + factor (no T)": lambda r: r["ident"] * r["bare"] / r["pred"]}
    models = {"no compensation": "mean", "traffic (time mean)": "mean", "traffic only": "mean",
              "traffic + temperature": "temperature", "traffic + factor (no T)": "factor"}
    found = np.isfinite(h["ident"]).mean(axis=0)
    print("modes identified in " + ", ".join(f"{x:.0%}" for x in found) + " of the windows")
    print(f"\nhealthy: windows {train_days}–{h['day'].max()}; damaged: the same windows with "
          f"the loss from window {damage_day}; alarms are windows at ERROR")
    print(f"{'monitor':>24} {'residual std per mode (% of f)':>31} | {'healthy: alarms':>15} "
          f"{'episodes':>8} {'rate':>6} {'stated':>6} | {'before loss':>11} {'after loss':>10} "
          f"{'first after':>11}")
    kept = None
    for name, feat in feats.items():
        model = models[name]
        tr = h["day"] < train_days
        F = feat(h)
        T = h["T"] if model == "temperature" else np.full(h["day"].size, np.nan)
        t = h["day"] * period_s
        b, res_h, lim = monitor(t[tr], F[tr], T[tr], t[~tr], F[~tr], h["T"][~tr], model)
        s = summarise(res_h, lim.rate_per_window)
        rel = b.cv_rms_hz / np.nanmean(F[tr], axis=0) * 100
        Fd = feat(dm)
        after = dm["day"] >= train_days
        res_d = assess_series(b, HealthSettings(model=model, false_alarm_days=FALSE_ALARM_DAYS,
                                                k=K, n=N, modes=4),
                              dm["day"][after] * period_s, Fd[after], dm["T"][after])
        delay = math.nan
        days = np.array([a.end_s / period_s for a in res_d])
        in_alarm = np.array(["ERROR" in (a.level,) + a.mode_levels for a in res_d])
        for day, al in zip(days, in_alarm):
            if day >= damage_day and al:
                delay = (day - damage_day) * period_s / DAY
                break
        before = in_alarm[days < damage_day].mean()
        after = in_alarm[days >= damage_day].mean()
        print(f"{name:>24} {'  '.join(f'{x:.2f}' for x in rel):>31} | {s.alarm_windows:>15} "
              f"{s.episodes:>8} {s.rate_per_window:>6.3f} {lim.rate_per_window:>6.3f} | "
              f"{before:>11.0%} {after:>10.0%} "
              f"{('%.3g days' % delay) if math.isfinite(delay) else 'never':>11}")
        print(f"{'':>24} {lim.calibration.promise(b.window_period_s)}")
        if name == "traffic + temperature":
            kept = (res_d, b)
    if chart:
        res_d, b = kept
        plot_control_chart(res_d, b, png_dir / chart,
                           title=f"{what}, traffic + temperature compensation: 2 % EI loss in "
                                 f"the middle span from window {damage_day} (dashed)",
                           damage_s=damage_day * period_s, origin_s=0.0)
        print(f"\nwrote {png_dir / chart}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--year", default=str(ROOT / "docs" / "data" / "twin_year.csv"))
    ap.add_argument("--png-dir", default=str(ROOT / "docs" / "images"))
    ap.add_argument("--also", nargs="*", default=[], metavar="CSV",
                    help="more twin CSVs beside the year: a year (one window a day) or a week "
                         "(a name with 'week': 10-minute windows, trained on days 0–3, damaged "
                         "from day 4); no chart")
    args = ap.parse_args()
    png = Path(args.png_dir)
    mast_study(png)
    year_study(Path(args.year), png)
    for extra in args.also:
        p = Path(extra)
        if "week" in p.name:
            year_study(p, png, 3 * 144, 4 * 144, 600.0, "twin week", None)
        else:
            year_study(p, png, what="twin year", chart=None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
