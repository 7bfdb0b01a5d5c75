"""Study: traffic-aware identification — the empty-deck samples — against today's whole-window
SSI, on the same recordings.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/traffic_aware_study.py [--minutes 60]

Twin of the 25 + 30 + 25 m bridge, four accelerometers at 50 Hz, ζ = 1.5 %, class-B road,
ambient load and sensor noise, flowing traffic with heavy trucks (cars, vans, two truck
classes) at 12–25 m/s. Ten-minute windows, half overlapping.

* **whole window** (what `identify` did alone): every sample of the window; the identified
  frequency compared with the monitor's window prediction (time mean of the exact loaded
  frequency over the window).
* **empty deck** (``oma/quiet.py``, ``monitoring.DeckOccupancy``): the samples when no vehicle
  was on the deck, from the traffic layouts at 10 Hz as a bag carries them (between two
  layouts the deck counts as occupied if it was at either), runs of at least 2 s; used
  when they add up to a fifth of the window — the runs *joined* end to end (the first form),
  or kept *apart* at their true times (``oma.identify(use=…)``: correlations from pairs of
  used samples at their true lag; what the identifier does now).
  The deck is then the bare bridge, so the identified frequency is compared with the bare one.

Reported per mode: mean (bias) and standard deviation (spread) of identified − reference (%),
and in how many windows the mode was found; at 5 and 10 vehicles a minute, and with the
middle span's EI 2 % low (identified shift against the exact solver's bare shift).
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
sys.path.insert(0, str(ROOT / "bench"))

from oma_study import MODES, bare_shapes, measured, run_dict  # noqa: E402

from bridge_modal import oma, solve, twin  # noqa: E402
from bridge_modal.core.model import Scenario  # noqa: E402
from bridge_modal.monitoring import PredictionHistory, Predictor  # noqa: E402
from bridge_modal.monitoring.identifier import DeckOccupancy, quiet_enough_s  # noqa: E402
from bridge_modal.oma.quiet import quiet_samples  # noqa: E402

WINDOW_S, STEP_S, LAYOUT_HZ = 600.0, 300.0, 10.0


def study(minutes: float, per_minute: float, loss: float, seed: int):
    d = run_dict(minutes, loss, seed)
    d["traffic"]["vehicles_per_minute"] = per_minute
    run = twin.load_run(d)
    resp = twin.simulate(run)
    shapes = bare_shapes(run.bridge)
    fs = run.sample_rate_hz
    wb = np.array([v.vehicle.wheelbase for v in resp.vehicles])
    # The layouts a bag would carry, and what the monitor makes of them.
    occ = DeckOccupancy(keep_s=run.duration_s + WINDOW_S)
    t_lay = np.arange(0.0, run.duration_s + 1e-9, 1.0 / LAYOUT_HZ)
    x_lay = resp.vehicle_x_m(t_lay)
    for i, t in enumerate(t_lay):
        on = (x_lay[i] + wb >= 0.0) & (x_lay[i] <= run.deck_length_m)
        occ.add(int(round(t * 1e9)), bool(on.any()))
    pred = Predictor(run.bridge, 5)
    hist = PredictionHistory(keep_s=run.duration_s + WINDOW_S)
    t_sol = np.arange(0.0, run.duration_s + 1e-9, 0.5)
    x_sol = resp.vehicle_x_m(t_sol)
    for i, t in enumerate(t_sol):
        js = np.flatnonzero((x_sol[i] + wb >= 0.0) & (x_sol[i] <= run.deck_length_m))
        f, _ = pred.predict(Scenario(run.bridge, tuple(
            resp.vehicles[j].vehicle.moved_to(float(x_sol[i, j])) for j in js)))
        hist.add(float(t), f)
    bare = np.array(pred.bare_hz[:MODES])
    whole, empty, joined, quiet_share = [], [], [], []
    end = WINDOW_S
    while end <= run.duration_s + 1e-9:
        sl = slice(int(round((end - WINDOW_S) * fs)), int(round(end * fs)))
        a = resp.acceleration_m_s2[sl]
        w = hist.window(end - WINDOW_S, end)
        ref = np.array(w.mean_hz[:MODES])
        modes = oma.identify(a, fs, f_min_hz=2.0, f_max_hz=20.0)
        whole.append(measured(modes, ref, shapes) / ref - 1)
        mask = occ.mask(int(round((end - WINDOW_S) * 1e9)), fs, a.shape[0])
        keep = quiet_samples(mask, fs)
        quiet_share.append(keep.mean())
        if keep.sum() / fs >= quiet_enough_s(WINDOW_S):
            me = oma.identify(a, fs, use=keep, f_min_hz=2.0, f_max_hz=20.0)
            empty.append(measured(me, bare, shapes) / bare - 1)
            mj = oma.identify(a[keep], fs, f_min_hz=2.0, f_max_hz=20.0)
            joined.append(measured(mj, bare, shapes) / bare - 1)
        else:
            empty.append(np.full(MODES, np.nan))
            joined.append(np.full(MODES, np.nan))
        end += STEP_S
    return (np.array(whole) * 100, np.array(empty) * 100, np.array(joined) * 100,
            float(np.mean(quiet_share)), run)


def table(name: str, rows: np.ndarray, ref: np.ndarray | None = None) -> str:
    d = rows if ref is None else rows - ref
    cells = []
    for k in range(MODES):
        x = d[:, k]
        ok = np.isfinite(x)
        cells.append(f"{np.nanmean(x):+6.3f} {np.nanstd(x):5.3f} {ok.sum():>2}/{ok.size:<2}"
                     if ok.any() else f"{'—':>6} {'—':>5} {0:>2}/{ok.size:<2}")
    return f"{name:>40} | " + " | ".join(cells)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    a = ap.parse_args()
    t0 = time.perf_counter()
    head = f"{'':>40} | " + " | ".join(f"{'mode ' + str(k + 1) + ': bias  std found':>19}"
                                       for k in range(MODES))
    for per_minute, seed in ((5.0, 11), (10.0, 21)):
        whole, empty, joined, share, _ = study(a.minutes, per_minute, 0.0, seed)
        print(f"\nhealthy, {per_minute:g} vehicles a minute, {a.minutes:g} min, "
              f"{len(whole)} windows of {WINDOW_S:g} s; the deck empty (runs ≥ 2 s) "
              f"{share:.0%} of the time ({time.perf_counter() - t0:.0f} s)")
        print(head)
        print(table("whole window − window prediction (%)", whole))
        print(table("empty deck, runs joined − bare (%)", joined))
        print(table("empty deck, runs apart − bare (%)", empty))
    # Damage: the middle span's EI 2 % low; the exact solver's bare shift is the oracle.
    whole, empty, joined, share, run = study(a.minutes / 2, 5.0, 0.02, 31)
    healthy = solve(Scenario(twin.load_run(run_dict(1.0, 0.0, 1)).bridge), modes=MODES)
    from bridge_modal.core.model import Bridge
    b = run.bridge
    ei = list(np.broadcast_to(b.flexural_rigidity, (len(b.spans),)))
    ei[1] *= 0.98
    damaged = solve(Scenario(Bridge(b.spans, tuple(ei), b.mass_per_length)), modes=MODES)
    shift = (np.array(damaged.frequencies_hz) / np.array(healthy.frequencies_hz) - 1) * 100
    print(f"\nmiddle span's EI 2 % low, 5 vehicles a minute, {a.minutes / 2:g} min: exact bare "
          f"shift {', '.join(f'{s:+.3f}' for s in shift)} %; identified (empty deck) − "
          "healthy bare, minus that shift (%)")
    print(head)
    print(table("runs joined: (identified/bare − 1) − shift", joined, shift))
    print(table("runs apart: (identified/bare − 1) − shift", empty, shift))
    print(table("whole window: (identified/pred. − 1) − shift", whole, shift))
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
