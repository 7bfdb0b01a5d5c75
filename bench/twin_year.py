"""A simulated year of monitoring from the twin, compressed to one identification window a day.

    .venv/bin/python bench/twin_year.py [--days 365] [--damage-day 250] [--jobs 2]
                                        [--out docs/data/twin_year.csv] [--traffic-aware]
    .venv/bin/python bench/twin_year.py --week [--traffic-aware]

Writes one CSV row per (run, day): the healthy year, and the damaged run from ``--damage-day``
on (the same days, seeds, weather and traffic, with the middle span's EI 2 % low). Each row is
what the monitor has at the end of a window: the window's mean deck temperature as a sensor
reads it (±0.3 °C), the identified frequency of each bare mode and its uncertainty
(``oma.identify`` + ``oma.tracking.match_modes``), the monitor's window-mean prediction for
the traffic (``monitoring.Predictor`` on the layouts at 1 Hz, ``monitoring.PredictionHistory``)
weighted by time and by the response energy (``oma.excitation_profile``, as the identifier
sends it), and the bare frequency. ``bench/alarm_study.py`` runs the three monitors on it.

Windows of 10 minutes on 25 + 30 + 25 m, four accelerometers at 50 Hz, ζ = 1.5 %, ambient load,
sensor noise, class-B road. Weather: mean 10 °C, seasonal ±11 °C (warmest on day 200), daily
±4 °C (warmest at 15:00), a day-to-day anomaly (AR(1), 0.8, σ 3 °C). The deck's EI moves −0.2 %/°C
about 15 °C and stiffens 1 %/°C below 0 °C (asphalt and bearings), so between a cold night and a
hot afternoon the first frequency moves by 6 % — far more than traffic or a 2 % stiffness loss.
Traffic density is random per window (0.3–12 vehicles a minute, fewer at night).
The window is at a random hour of the day.

``--traffic-aware``: each window identified as the identifier does by default with a bridge —
from the samples when the deck was empty (layouts at 10 Hz, ``monitoring.DeckOccupancy``,
``oma.identify(use=…)``) when they add up to enough, the excitation profile zero elsewhere, so
the weighted prediction is the bare bridge's; else the whole window. The same days, seeds,
weather and traffic (``docs/data/twin_year_traffic_aware.csv``).

``--week``: continuous monitoring instead — seven days of back-to-back 10-minute windows
(1 008; the ``day`` column is then the window's number), the damaged run from window 576
(day 4). Weather: 12 °C warming 0.5 °C a day, daily ±4 °C (warmest at 15:00), an hourly
anomaly (AR(1), 0.9 per hour, σ 1 °C); traffic by the hour of day as above
(``docs/data/twin_week[_traffic_aware].csv``).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal import oma, solve, twin  # noqa: E402
from bridge_modal.core.model import Bridge, Scenario  # noqa: E402
from bridge_modal.monitoring import PredictionHistory, Predictor  # noqa: E402
from bridge_modal.oma.excitation import BLOCK_S  # noqa: E402
from bridge_modal.oma.tracking import match_modes  # noqa: E402
from bridge_modal.monitoring.identifier import (DeckOccupancy, empty_deck_profile,  # noqa: E402
                                                quiet_enough_s)
from bridge_modal.oma.quiet import quiet_samples  # noqa: E402

SENSORS = [12.5, 33.0, 47.0, 67.5]
MODES = 4
FS = 50.0
WINDOW_S = 600.0
BRIDGE = dict(spans=[25.0, 30.0, 25.0], flexural_rigidity=7.9586e10, mass_per_length=2.0e4)
THERMAL = dict(reference_c=15.0, alpha_per_c=-2.0e-3, freezing_c=0.0,
               freezing_alpha_per_c=1.0e-2)
LOSS = 0.02


def weather(days: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per day: the window's hour, its deck temperature (°C) and vehicles a minute."""
    rng = np.random.default_rng(seed)
    anomaly = np.zeros(days)
    for d in range(1, days):
        anomaly[d] = 0.8 * anomaly[d - 1] + rng.normal(0.0, 3.0 * np.sqrt(1 - 0.64))
    hour = rng.uniform(0.0, 24.0, days)
    day = np.arange(days)
    temp = (10.0 + 11.0 * np.cos(2 * np.pi * (day - 200) / 365.25)
            + 4.0 * np.cos(2 * np.pi * (hour - 15.0) / 24.0) + anomaly)
    busy = 0.3 + 0.7 * np.exp(-0.5 * ((hour - 13.0) / 5.0) ** 2)
    rate = np.clip(busy * rng.lognormal(np.log(5.0), 0.6, days), 0.3, 12.0)
    return hour, temp, rate


#: The week: windows, and the first damaged one.
WEEK_WINDOWS, WEEK_DAMAGE = 7 * 144, 4 * 144


def weather_week(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per window of the week: its hour of day, deck temperature (°C), vehicles a minute."""
    rng = np.random.default_rng(seed)
    t_h = np.arange(WEEK_WINDOWS) * WINDOW_S / 3600.0 + WINDOW_S / 7200.0
    hour = t_h % 24.0
    anomaly = np.zeros(WEEK_WINDOWS)
    q = 0.9 ** (WINDOW_S / 3600.0)             # 0.9 per hour, per window
    for i in range(1, WEEK_WINDOWS):
        anomaly[i] = q * anomaly[i - 1] + rng.normal(0.0, 1.0 * np.sqrt(1 - q * q))
    temp = 12.0 + 0.5 * t_h / 24.0 + 4.0 * np.cos(2 * np.pi * (hour - 15.0) / 24.0) + anomaly
    busy = 0.3 + 0.7 * np.exp(-0.5 * ((hour - 13.0) / 5.0) ** 2)
    rate = np.clip(busy * rng.lognormal(np.log(5.0), 0.6, WEEK_WINDOWS), 0.3, 12.0)
    return hour, temp, rate


def run_dict(temp_c: float, rate: float, loss: float, seed: int) -> dict:
    run = dict(bridge=BRIDGE, vehicle_classes=str(ROOT / "config" / "vehicle_classes.yaml"),
               traffic=dict(vehicles_per_minute=float(rate),
                            classes=dict(car=0.6, van=0.2, anchor_truck=0.15,
                                         paper_truck=0.05),
                            speed_m_s=[12.0, 25.0]),
               sensors=[dict(name=f"a{i + 1}", x=x) for i, x in enumerate(SENSORS)],
               duration_s=WINDOW_S, sample_rate_hz=FS, damping_ratio=0.015,
               roughness="B", ambient="default", seed=seed,
               temperature=dict(mean_c=float(temp_c), **THERMAL),
               noise={"acceleration_m_s2_per_sqrt_hz": 2e-5})
    if loss:
        run["damage"] = [dict(span=1, loss=loss, start_s=0.0)]
    return run


def bare_shapes() -> np.ndarray:
    """The bare modes' deck shapes at the sensors, (sensors, MODES)."""
    bare = solve(Scenario(Bridge(**{k: tuple(v) if isinstance(v, list) else v
                                    for k, v in BRIDGE.items()})), modes=MODES, n_samples=801)
    return np.array([[np.interp(x, m.x_m, m.deflection) for x in SENSORS]
                     for m in bare.modes]).T


def empty_deck(resp, run) -> np.ndarray:
    """Per sample, whether the deck was empty in a run of ≥ 2 s, from layouts at 10 Hz as a bag
    carries them (``oma/quiet.py``)."""
    occ = DeckOccupancy(keep_s=2 * WINDOW_S)
    wb = np.array([v.vehicle.wheelbase for v in resp.vehicles])
    t = np.arange(0.0, WINDOW_S + 1e-9, 0.1)
    x = resp.vehicle_x_m(t) if wb.size else np.zeros((t.size, 0))
    for i, ti in enumerate(t):
        occ.add(int(round(ti * 1e9)),
                bool(((x[i] + wb >= 0.0) & (x[i] <= run.deck_length_m)).any()))
    return quiet_samples(occ.mask(0, FS, resp.acceleration_m_s2.shape[0]), FS)


def one_window(job: tuple) -> list:
    """Simulate, identify and predict one window; the CSV row."""
    run_name, day, hour, temp, rate, loss, shapes, aware = job
    seed = 1000 + day
    run = twin.load_run(run_dict(temp, rate, loss, seed))
    resp = twin.simulate(run)
    predictor = Predictor(run.bridge, MODES + 1)
    hist = PredictionHistory(keep_s=2 * WINDOW_S)
    t_layout = np.arange(0.0, WINDOW_S + 1e-9, 1.0)
    x = resp.vehicle_x_m(t_layout)
    wb = np.array([v.vehicle.wheelbase for v in resp.vehicles])
    for i, t in enumerate(t_layout):
        on = np.flatnonzero((x[i] + wb >= 0.0) & (x[i] <= run.deck_length_m)) if wb.size \
            else []
        vehicles = tuple(resp.vehicles[j].vehicle.moved_to(float(x[i, j])) for j in on)
        f, _ = predictor.predict(Scenario(run.bridge, vehicles))
        hist.add(float(t), f)
    w = hist.window(0.0, WINDOW_S)
    # What the identifier sends with each window: the response energy second by second.
    acc = resp.acceleration_m_s2
    profile = oma.excitation_profile(acc, FS, f_min_hz=2.0, f_max_hz=20.0)
    keep = empty_deck(resp, run) if aware else None
    if keep is not None and keep.sum() / FS >= quiet_enough_s(WINDOW_S):
        profile = empty_deck_profile(profile, keep, FS)
    else:
        keep = None
    we = hist.window(0.0, WINDOW_S, (BLOCK_S, profile))
    modes = oma.identify(acc, FS, use=keep, f_min_hz=2.0, f_max_hz=20.0)
    # Temperature moves the modes by up to ~8 %: a wide band, the shape decides.
    matches = match_modes(modes, we.mean_hz[:MODES], shapes, max_relative=0.12)
    ident = [m.frequency_hz if not m.split else float("nan") for m in matches]
    std = [modes[m.index].frequency_std_hz if m.index >= 0 and not m.split else float("nan")
           for m in matches]
    rng = np.random.default_rng(seed + 7)
    t_read = float(np.mean(run.temperature.temperature_c(resp.t_s))) + rng.normal(0.0, 0.3)
    return ([run_name, day, f"{hour:.3f}", f"{t_read:.3f}", f"{rate:.3f}",
             len(resp.vehicles)]
            + [f"{v:.6f}" for v in ident] + [f"{v:.6f}" for v in std]
            + [f"{v:.6f}" for v in w.mean_hz[:MODES]]
            + [f"{v:.6f}" for v in we.mean_hz[:MODES]]
            + [f"{v:.6f}" for v in predictor.bare_hz[:MODES]])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--days", type=int, default=365)
    ap.add_argument("--damage-day", type=int, default=250)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=None,
                    help="default docs/data/twin_year.csv (twin_year_traffic_aware.csv)")
    ap.add_argument("--traffic-aware", action="store_true")
    ap.add_argument("--week", action="store_true",
                    help="a continuous week of 10-minute windows (see the module doc)")
    args = ap.parse_args()
    if args.out is None:
        args.out = str(ROOT / "docs" / "data" / (("twin_week" if args.week else "twin_year")
                                                 + ("_traffic_aware" if args.traffic_aware
                                                    else "") + ".csv"))
    out = Path(args.out)
    if out.exists():
        print(f"twin_year: {out} exists; give another --out", file=sys.stderr)
        return 2
    if args.week:
        hour, temp, rate = weather_week(2027)
        args.days, args.damage_day = WEEK_WINDOWS, WEEK_DAMAGE
    else:
        hour, temp, rate = weather(args.days, 2026)
    shapes = bare_shapes()
    aware = args.traffic_aware
    jobs = [("healthy", d, hour[d], temp[d], rate[d], 0.0, shapes, aware)
            for d in range(args.days)]
    jobs += [("damaged", d, hour[d], temp[d], rate[d], LOSS, shapes, aware)
             for d in range(args.damage_day, args.days)]
    header = (["run", "day", "hour", "temperature_c", "vehicles_per_minute", "vehicles"]
              + [f"identified_hz_{k + 1}" for k in range(MODES)]
              + [f"identified_std_hz_{k + 1}" for k in range(MODES)]
              + [f"predicted_hz_{k + 1}" for k in range(MODES)]
              + [f"predicted_weighted_hz_{k + 1}" for k in range(MODES)]
              + [f"bare_hz_{k + 1}" for k in range(MODES)])
    t0 = time.perf_counter()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".partial")
    with open(tmp, "x", newline="") as fh, ProcessPoolExecutor(args.jobs) as pool:
        w = csv.writer(fh)
        w.writerow(header)
        for i, row in enumerate(pool.map(one_window, jobs, chunksize=4)):
            w.writerow(row)
            if (i + 1) % 50 == 0:
                print(f"{i + 1}/{len(jobs)} windows ({time.perf_counter() - t0:.0f} s)",
                      flush=True)
    os.link(tmp, out)
    os.unlink(tmp)
    print(f"wrote {out}: {len(jobs)} windows in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
