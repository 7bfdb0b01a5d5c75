"""Study: measured frequencies from the twin's accelerations, compared with the monitor's
prediction over each OMA window, against the bare bridge and against the old instantaneous
comparison — on healthy runs (false alarms) and damaged ones (detection), in two traffic
regimes.

    .venv/bin/python bench/oma_study.py [--minutes 60] [--damaged-minutes 30] [--png FILE]

All on 25 + 30 + 25 m, four accelerometers at 50 Hz, ζ = 1.5 %, ambient load, sensor noise.

* **flowing**: heavy mixed traffic (8 vehicles a minute, 30 % trucks) at 12–25 m/s on a class-B
  road; one healthy run, and runs with the middle span's EI 1, 2 and 4 % low from the start.
* **queued**: each window is a queue of 3–9 vehicles standing on the deck (a jam or a red light
  at the end of the bridge), a new queue every window; healthy, and 1, 2, 4 % loss.

Windows of 5 minutes (50 % overlap when flowing) are identified by ``bridge_modal.oma.identify``;
each bare mode's measured counterpart is chosen by ``bridge_modal.oma.tracking.match_modes``
(within 5 % of the window's prediction, MAC ≥ 0.8 with the bare deck shape at the sensors);
a traffic-split match is not graded. The monitor's prediction comes from the exact
solver on the traffic layouts at 2 Hz (``monitoring.Predictor``), as the node makes it; the
window figure is the time-weighted mean over the window (``monitoring.PredictionHistory``),
the instantaneous one is the layout at the window's end (the old comparison). Thresholds are
the shipped three-span config's: WARN at 0.5 %, ERROR at 1 %.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal import oma, solve, twin  # noqa: E402
from bridge_modal.core.model import Scenario  # noqa: E402
from bridge_modal.monitoring import PredictionHistory, Predictor  # noqa: E402
from bridge_modal.oma.tracking import match_modes  # noqa: E402

SENSORS = [12.5, 33.0, 47.0, 67.5]
MODES = 4
WARN, ERROR = 0.5, 1.0


def run_dict(minutes: float, loss: float, seed: int) -> dict:
    run = dict(bridge=dict(spans=[25.0, 30.0, 25.0], flexural_rigidity=7.9586e10,
                           mass_per_length=2.0e4),
               vehicle_classes=str(ROOT / "config" / "vehicle_classes.yaml"),
               traffic=dict(vehicles_per_minute=8, classes=dict(car=0.5, van=0.2,
                                                                anchor_truck=0.2,
                                                                paper_truck=0.1),
                            speed_m_s=[12.0, 25.0]),
               sensors=[dict(name=f"a{i + 1}", x=x) for i, x in enumerate(SENSORS)],
               duration_s=60.0 * minutes, sample_rate_hz=50.0, damping_ratio=0.015,
               roughness="B", ambient="default", seed=seed,
               noise={"acceleration_m_s2_per_sqrt_hz": 2e-5})
    if loss:
        run["damage"] = [dict(span=1, loss=loss, start_s=0.0)]
    return run


def bare_shapes(bridge) -> np.ndarray:
    """The bare modes' deck shapes at the sensors, (sensors, MODES)."""
    bare = solve(Scenario(bridge), modes=MODES, n_samples=801)
    return np.array([[np.interp(x, m.x_m, m.deflection) for x in SENSORS]
                     for m in bare.modes]).T


def measured(modes, reference_hz, shapes) -> np.ndarray:
    """Each mode's identified counterpart (Hz; NaN if none or traffic-split)."""
    return np.array([m.frequency_hz if not m.split else np.nan
                     for m in match_modes(modes, reference_hz, shapes)])


def queued_windows(loss: float, n: int, seed: int, predictor: Predictor, shapes) -> list:
    """n windows of 5 minutes, each with a new queue of vehicles standing on the deck."""
    rng = np.random.default_rng(seed)
    kinds = ["car", "car", "van", "anchor_truck", "paper_truck"]
    from bridge_modal.io.scenario import load_vehicle_classes
    classes = load_vehicle_classes(ROOT / "config" / "vehicle_classes.yaml")
    out = []
    for w in range(n):
        x, vehicles = 2.0 + rng.uniform(0, 20.0), []
        for i in range(int(rng.integers(3, 10))):
            kind = kinds[int(rng.integers(len(kinds)))]
            p = classes[kind]
            if x + p["wheelbase"] > 78.0:
                break
            vehicles.append(dict(id=f"q{i}", x=round(x, 2), speed_m_s=0.0, **p))
            x += p["wheelbase"] + rng.uniform(1.5, 8.0)
        d = run_dict(5.0, loss, seed * 100 + w)
        d.pop("traffic")
        d["vehicles"] = vehicles
        d["roughness"] = "none"
        run = twin.load_run(d)
        resp = twin.simulate(run)
        f, _ = predictor.predict(Scenario(run.bridge, tuple(tv.vehicle for tv in run.vehicles)))
        f = np.array(f[:MODES])
        modes = oma.identify(resp.acceleration_m_s2, 50.0, f_min_hz=2.0, f_max_hz=20.0)
        out.append((measured(modes, f, shapes), f, f, np.array(predictor.bare_hz[:MODES])))
    return out


def windows_of(run, resp, predictor: Predictor, shapes, window_s: float = 300.0,
               step_s: float = 150.0):
    """Per window: identified, window-mean, instantaneous and bare frequency of each mode."""
    hist = PredictionHistory(keep_s=run.duration_s + window_s)
    base = run.bridge
    t_layout = np.arange(0.0, run.duration_s + 1e-9, 0.5)
    x = resp.vehicle_x_m(t_layout)
    wb = np.array([v.vehicle.wheelbase for v in resp.vehicles])
    inst = {}
    for i, t in enumerate(t_layout):
        on = np.flatnonzero((x[i] + wb >= 0.0) & (x[i] <= run.deck_length_m))
        vehicles = tuple(resp.vehicles[j].vehicle.moved_to(float(x[i, j])) for j in on)
        f, _ = predictor.predict(Scenario(base, vehicles))
        hist.add(float(t), f)
        inst[round(float(t), 3)] = f
    out = []
    fs = run.sample_rate_hz
    end = window_s
    while end <= run.duration_s + 1e-9:
        sl = slice(int(round((end - window_s) * fs)), int(round(end * fs)))
        modes = oma.identify(resp.acceleration_m_s2[sl], fs, f_min_hz=2.0, f_max_hz=20.0)
        w = hist.window(end - window_s, end)
        ident = measured(modes, w.mean_hz[:MODES], shapes)
        out.append((ident, np.array(w.mean_hz[:MODES]),
                    np.array(inst[round(end, 3)][:MODES]), np.array(predictor.bare_hz[:MODES])))
        end += step_s
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--damaged-minutes", type=float, default=30.0)
    ap.add_argument("--png", default=str(ROOT / "docs" / "images" / "oma_study.png"))
    args = ap.parse_args()
    t0 = time.perf_counter()
    base = twin.load_run(run_dict(1.0, 0.0, 1)).bridge
    shapes = bare_shapes(base)
    regimes: dict[str, dict[float, list]] = {"flowing": {}, "queued": {}}
    for loss, minutes, seed in ((0.0, args.minutes, 11), (0.01, args.damaged_minutes, 12),
                                (0.02, args.damaged_minutes, 13),
                                (0.04, args.damaged_minutes, 14)):
        run = twin.load_run(run_dict(minutes, loss, seed))
        resp = twin.simulate(run)
        predictor = Predictor(run.bridge, 5)
        regimes["flowing"][loss] = windows_of(run, resp, predictor, shapes)
        n = max(4, int(minutes / 5))
        regimes["queued"][loss] = queued_windows(loss, n, seed, Predictor(run.bridge, 5),
                                                 shapes)
        print(f"{loss:.0%} loss: flowing {len(run.vehicles)} vehicles, "
              f"{len(regimes['flowing'][loss])} windows; queued {n} windows "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)

    def dev(rows, which):
        ident = np.array([r[0] for r in rows])
        ref = np.array([r[which] for r in rows])
        return (ident - ref) / ref * 100.0

    for name, results in regimes.items():
        healthy = results[0.0]
        print(f"\n{name}: healthy, {len(healthy)} windows of 5 min; identified − reference "
              "(%), per mode")
        refs = ((3, "bare"), (2, "instant"), (1, "window")) if name == "flowing" else \
            ((3, "bare"), (1, "prediction"))
        print(f"{'':>6}" + "".join(f"{'vs ' + r + ': mean':>18}{'std':>7}" for _, r in refs)
              + f"{'shrink':>8}{'found':>7}")
        for k in range(MODES):
            cells = ""
            for which, _ in refs:
                d = dev(healthy, which)[:, k]
                cells += f"{np.nanmean(d):>+18.3f}{np.nanstd(d):>7.3f}"
            db, dw = dev(healthy, 3)[:, k], dev(healthy, 1)[:, k]
            ok = np.isfinite(dw)
            print(f"mode {k + 1}" + cells + f"{np.nanstd(db) / np.nanstd(dw):>7.1f}×"
                  f"{ok.sum():>4}/{ok.size}")
        print(f"{name}: alarm rates (fraction of window-modes at WARN ≥ 0.5 % / ERROR ≥ 1 %)")
        print(f"{'run':>10}" + "".join(f"{r:>16}" for _, r in refs))
        for loss, rows in results.items():
            cells = []
            for which, _ in refs:
                d = np.abs(dev(rows, which))
                d = d[np.isfinite(d)]
                cells.append(f"{np.mean(d >= WARN):.2f} / {np.mean(d >= ERROR):.2f}")
            print(f"{('healthy' if loss == 0 else f'{loss:.0%} loss'):>10}"
                  + "".join(f"{c:>16}" for c in cells))
    results = regimes["flowing"]
    healthy = results[0.0]

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for loss, rows in results.items():
        dw = dev(rows, 1)
        axes[1].plot(np.arange(len(rows)), dw[:, 3], "o-", ms=3,
                     label="healthy" if loss == 0 else f"{loss:.0%} loss")
    for which, name in ((3, "vs bare"), (2, "vs instantaneous"), (1, "vs window mean")):
        d = dev(healthy, which)
        axes[0].plot(np.arange(len(healthy)), d[:, 0], "o-", ms=3, label=name)
    for ax in axes:
        ax.axhspan(-WARN, WARN, color="0.9")
        ax.set_xlabel("window (5 min, 50 % overlap)")
    axes[0].set_ylabel("identified − reference (%), mode 1, healthy")
    axes[1].set_ylabel("identified − window prediction (%), mode 4")
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.png, dpi=110)
    print(f"\nwrote {args.png} ({time.perf_counter() - t0:.0f} s in all)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
