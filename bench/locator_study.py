"""Where and how much under flowing traffic: the per-span locator (``monitoring/locator.py``)
on twin recordings of the three-span bridge, healthy and with a 2 % EI loss of each span in
turn, judged against a baseline fitted on separate healthy recordings (three by default, other
traffic seeds: one recording's identified frequencies sit off the next's by more than their
window-to-window scatter, and a baseline from one recording cannot know by how much).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/locator_study.py [--minutes 60] [--loss 0.02]
        [--bridge three|unequal]

``--bridge unequal``: the second layout, 20 + 34 + 27 m with EI 6, 9, 7 ·10¹⁰ N·m² and m 1.8,
2.2, 2.0 ·10⁴ kg/m (no symmetry: every span's loss moves the modes its own way), sensors at
10, 30, 45 and 66 m.

Each recording: flowing traffic (5 vehicles a minute: cars, vans, trucks, both directions),
class-B road, four sensors at 50 Hz, ζ = 1.5 %, the damage from the start. Windows of 120 s
without overlap. The baseline (mean model: a constant temperature) is fitted on the healthy
training recordings' compensated frequencies; without it, flowing traffic's own bias of the
compensated frequencies (docs/oma.md) would read as a change. Prints one row per case: the
attribution after the last window, the span(s) named, the one-span size ± σ, the per-span
fit, and when the right span was first named for good; then whether the identified shapes
joined the frequencies (at which sensors).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal import twin                                          # noqa: E402
from bridge_modal.workflows.baseline_file import write_baseline              # noqa: E402
from bridge_modal.workflows.node_config import load_node_parameters          # noqa: E402
from bridge_modal.workflows.twin_bag import write_twin_bag                   # noqa: E402
from bridge_modal.monitoring.baseline import TrainingSet, fit_baseline  # noqa: E402
from bridge_modal.monitoring.calibration import (between_sessions_variance,  # noqa: E402
                                                 lag1_correlation)
from bridge_modal.monitoring.identifier import IdentifierSettings     # noqa: E402
from bridge_modal.monitoring.settings import MonitorSettings             # noqa: E402
from bridge_modal.offline_monitor import identifier_from_recording, monitor_recording  # noqa

CONFIG = ROOT / "config" / "three_span_paper.yaml"
WINDOW_S = 120.0
#: The layouts: bridge and sensor positions (m).
BRIDGES = {
    "three": (dict(spans=[25.0, 30.0, 25.0], flexural_rigidity=[7.9586e10] * 3,
                   mass_per_length=[2.0e4] * 3), [12.5, 33.0, 47.0, 67.5]),
    "unequal": (dict(spans=[20.0, 34.0, 27.0], flexural_rigidity=[6e10, 9e10, 7e10],
                     mass_per_length=[1.8e4, 2.2e4, 2.0e4]), [10.0, 30.0, 45.0, 66.0]),
}


def recording(path: Path, minutes: float, seed: int, span: int | None, loss: float,
              layout: str = "three", stretch: tuple[float, float] | None = None) -> Path:
    """A twin bag of flowing traffic on the bridge ``layout`` (damage of ``span`` by
    ``loss`` from the start, or none; over ``stretch`` = (from, to) m from the span's left
    support, or the whole span)."""
    bridge, sensors = BRIDGES[layout]
    run = dict(
        bridge=dict(bridge),
        vehicle_classes=str(ROOT / "config" / "vehicle_classes.yaml"),
        traffic=dict(vehicles_per_minute=5.0, classes=dict(car=0.6, van=0.25, anchor_truck=0.15),
                     speed_m_s=[12.0, 25.0], directions="both"),
        sensors=[dict(name=f"a{i}", x=x) for i, x in enumerate(sensors)],
        duration_s=60.0 * minutes, sample_rate_hz=50.0, damping_ratio=0.015, roughness="B",
        ambient="default", temperature=15.0, seed=seed,
        noise={"acceleration_m_s2_per_sqrt_hz": 2e-5})
    if span is not None:
        run["damage"] = [dict(span=span, loss=loss, start_s=0.0, end_s=0.0)]
        if stretch is not None:
            run["damage"][0].update(from_m=stretch[0], to_m=stretch[1])
    r = twin.load_run(run)
    write_twin_bag(path, r, twin.simulate(r))
    return path


def monitor_settings(layout: str) -> MonitorSettings:
    """The monitor's settings for the bridge ``layout`` (the paper config, its bridge
    replaced)."""
    b = BRIDGES[layout][0]
    return MonitorSettings({**load_node_parameters(CONFIG), "bridge.spans": b["spans"],
                            "bridge.flexural_rigidity": b["flexural_rigidity"],
                            "bridge.mass_per_length": b["mass_per_length"]}, [CONFIG.parent])


def training_baseline(recordings: list[tuple[list[float], np.ndarray]], minutes: float):
    """The mean-model baseline of healthy recordings (per recording its window ends, s, and
    compensated frequencies, (windows, modes), Hz), laid on one timeline, each recording an
    hour after the last; modes found in fewer than 12 windows left out."""
    gap = 60.0 * minutes + 3600.0
    t_all = [t + r * gap for r, (ts, _) in enumerate(recordings) for t in ts]
    F = np.vstack([np.asarray(f, float) for _, f in recordings])
    keep = [j for j in range(F.shape[1]) if np.isfinite(F[:, j]).sum() >= 12]
    return fit_baseline(TrainingSet.of(np.array(t_all), F[:, keep], None,
                                       [j + 1 for j in keep]), "mean")


def judge(bag: Path, baseline_file: str | None, traffic_aware: bool = True,
          layout: str = "three"):
    settings = monitor_settings(layout)
    if baseline_file:
        settings = settings.with_baseline_file(baseline_file)
    ident = identifier_from_recording([bag], settings, window_s=WINDOW_S)
    ident = IdentifierSettings({**ident.values, "window_overlap": 0.0,
                                "traffic_aware": traffic_aware})
    return monitor_recording([bag], settings, ident, max_solve_rate_hz=2.0,
                             traffic_aware=traffic_aware)


def case(job) -> dict:
    name, minutes, seed, span, loss, folder, baseline_file, aware, layout = job
    bag = recording(Path(folder) / f"{name}.mcap", minutes, seed, span, loss, layout)
    run = judge(bag, baseline_file, aware, layout)
    out = {"name": name, "span": span}
    if baseline_file is None:
        # The training run: each window's compensated frequency per bare mode.
        ends = sorted({r.window_end_s for r in run.rows})
        m = max(r.mode for r in run.rows)
        F = np.full((len(ends), m), np.nan)
        for r in run.rows:
            F[ends.index(r.window_end_s), r.mode - 1] = r.compensated_hz
        out["t"], out["F"] = ends, F.tolist()
        return out
    est = run.spans
    e = est[-1]
    first = math.nan
    if span is not None:
        for i, x in enumerate(est):
            if all(y.attribution == "span" and span in y.spans for y in est[i:]):
                first = x.end_s
                break
    out.update(shapes=run.spans_shapes, attribution=e.attribution, named=e.spans, one=e.one_span_percent,
               one_sd=e.one_span_std_percent, per_span=e.change_percent,
               per_span_sd=e.std_percent, first_s=first, windows=e.windows,
               wrong=sum(y.attribution == "span" and (span is None or span not in y.spans)
                         for y in est), n=len(est),
               wrong_calls=sorted({f"{','.join(map(str, y.spans))} at {y.end_s / 60:.0f} min"
                                   for y in est if y.attribution == "span" and
                                   (span is None or span not in y.spans)}))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--loss", type=float, default=0.02)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--whole-windows", action="store_true",
                    help="identify whole windows (as before the traffic-aware identification)")
    ap.add_argument("--bridge", choices=sorted(BRIDGES), default="three")
    ap.add_argument("--train-recordings", type=int, default=3,
                    help="healthy training recordings (other traffic seeds) of --minutes each: "
                         "the baseline then sees how much one recording differs from the next")
    a = ap.parse_args(argv)
    aware = not a.whole_windows
    with tempfile.TemporaryDirectory() as folder:
        with ProcessPoolExecutor(a.jobs) as ex:
            trains = list(ex.map(case, [(f"training {r}", a.minutes, 11 + 100 * r, None, 0.0,
                                         folder, None, aware, a.bridge)
                                        for r in range(a.train_recordings)]))
        base = training_baseline([(tr["t"], np.array(tr["F"])) for tr in trains], a.minutes)
        n_train = sum(len(tr["t"]) for tr in trains)
        bfile = str(Path(folder) / "baseline.json")
        write_baseline(bfile, base)
        sd = np.sqrt(np.diag(base.residual_cov)) / base.coefficients[:, 0] * 100
        rho = lag1_correlation(base.cv_t_s, base.cv_residuals_hz,
                               np.sqrt(np.diag(base.residual_cov)), base.window_period_s)
        var_b, sessions = between_sessions_variance(base.cv_t_s, base.cv_residuals_hz,
                                                    base.window_period_s)
        print(f"baseline: mean model from {n_train} windows of {WINDOW_S:g} s in "
              f"{a.train_recordings} recording(s) "
              f"(modes {list(base.modes)}, found {list(base.found)}); residual σ per mode "
              + ", ".join(f"{x:.2f} %" for x in sd)
              + f"; lag-1 correlation of its residuals {rho:.2f}; between recordings σ "
              + ", ".join(f"{x:.2f} %" for x in np.sqrt(var_b) / base.coefficients[:, 0] * 100)
              + f" ({sessions} sessions)")
        jobs = [("healthy", a.minutes, 12, None, a.loss, folder, bfile, aware, a.bridge)] + [
            (f"span {s} −{100 * a.loss:g} %", a.minutes, 12, s, a.loss, folder, bfile, aware,
             a.bridge) for s in range(3)]
        with ProcessPoolExecutor(a.jobs) as ex:
            rows = list(ex.map(case, jobs))
    print(f"\n{a.bridge} bridge, {a.minutes:g} min of flowing traffic per case, windows of "
          f"{WINDOW_S:g} s; the "
          "damage from the start; "
          + ("traffic-aware identification (the empty deck)" if aware else "whole windows"))
    print(f"{'case':<14} {'attribution':<11} {'named':<8} {'one span (%)':>14} "
          f"{'per span (%) ± σ':<40} {'named for good':>15} {'wrong calls':>12}")
    for r in rows:
        per = ", ".join(f"{c:+.2f}±{s:.2f}" for c, s in zip(r["per_span"], r["per_span_sd"]))
        first = "—" if math.isnan(r["first_s"]) else f"{r['first_s'] / 60:.0f} min"
        print(f"{r['name']:<14} {r['attribution']:<11} {','.join(map(str, r['named'])):<8} "
              f"{r['one']:>+7.2f} ± {r['one_sd']:.2f} {per:<40} {first:>15} "
              f"{r['wrong']:>5} of {r['n']}"
              + (f" (named {' / '.join(r['wrong_calls'])})" if r["wrong_calls"] else ""))
    print("shapes: " + "; ".join(sorted({r["shapes"] for r in rows})))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
