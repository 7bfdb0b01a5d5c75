"""Traffic-aware identification on bridges it was not tuned on (``twin/unseen.py``, flowing
traffic): the visible bare modes found within 1.5 % and the error of each, for the whole window
and for the empty deck — its runs joined end to end (before) or kept apart in the correlations
(``oma.identify(use=…)``, now) — with and without the model's guide.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/traffic_aware_unseen.py [--seeds 401:405]

The occupancy is what a bag's layouts give (10 Hz, ``monitoring.DeckOccupancy``), the empty
runs those of ``oma/quiet.py``.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal import oma, twin                                        # noqa: E402
from bridge_modal.monitoring.identifier import DeckOccupancy, quiet_enough_s  # noqa: E402
from bridge_modal.oma.quiet import quiet_samples                         # noqa: E402
from bridge_modal.twin import unseen                                     # noqa: E402

CLASSES = str(ROOT / "config" / "vehicle_classes.yaml")
LAYOUT_HZ = 10.0
METHODS = ("whole window", "empty deck, joined", "empty deck, apart")


def occupancy(run, resp) -> np.ndarray:
    """Per sample, whether a vehicle was on the deck, as the layouts of a bag tell it."""
    occ = DeckOccupancy(keep_s=run.duration_s + 60)
    wb = np.array([v.vehicle.wheelbase for v in resp.vehicles])
    t = np.arange(0.0, run.duration_s + 1e-9, 1.0 / LAYOUT_HZ)
    x = resp.vehicle_x_m(t) if wb.size else np.zeros((t.size, 0))
    for i, ti in enumerate(t):
        on = (x[i] + wb >= 0.0) & (x[i] <= run.deck_length_m)
        occ.add(int(round(ti * 1e9)), bool(on.any()))
    n = resp.acceleration_m_s2.shape[0]
    return occ.mask(0, run.sample_rate_hz, n)


def one(seed: int) -> list:
    run = twin.load_run(unseen.unseen_run(seed, "flow", CLASSES))
    resp = twin.simulate(run)
    t = unseen.truth(run)
    fs, acc = run.sample_rate_hz, resp.acceleration_m_s2
    keep = quiet_samples(occupancy(run, resp), fs)
    enough = keep.sum() / fs >= quiet_enough_s(run.duration_s)
    out = []
    for guided in (False, True):
        g = oma.Guide(t.bare_hz, t.shapes) if guided else None
        for method in METHODS:
            t0 = time.perf_counter()
            if method == "whole window" or not enough:
                modes = oma.identify(acc, fs, guide=g)
            elif method == "empty deck, joined":
                modes = oma.identify(acc[keep], fs, guide=g)
            else:
                modes = oma.identify(acc, fs, guide=g, use=keep)
            dt = time.perf_counter() - t0
            f = np.array([m.frequency_hz for m in modes])
            err = []
            for ft in t.bare_hz:
                d = np.abs(f / ft - 1) if f.size else np.array([np.inf])
                err.append(float(d.min()) if d.min() <= 0.015 else np.nan)
            out.append((seed, len(run.bridge.spans), guided, method, t.bare_hz, err,
                        float(keep.mean()), dt))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="401:405", help="first:last (exclusive)")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    lo, hi = (int(v) for v in a.seeds.split(":"))
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = [r for rs in ex.map(one, range(lo, hi)) for r in rs]
    print(f"unseen bridges {lo}…{hi - 1}, flowing traffic, 10 min, five sensors at 100 Hz: "
          "visible bare modes found within 1.5 %, |error| (%)")
    print(f"{'guide':<6} {'method':<20} {'found':>9} {'lowest':>8} {'median':>8} {'max':>7} "
          f"{'s/rec':>6}")
    for guided in (False, True):
        for method in METHODS:
            sel = [r for r in rows if r[2] == guided and r[3] == method]
            e = np.array([x for r in sel for x in r[5]], float)
            low = sum(1 for r in sel if not np.isnan(r[5][0]))
            ok = e[~np.isnan(e)] * 100
            print(f"{'yes' if guided else 'no':<6} {method:<20} {ok.size:>4}/{e.size:<4} "
                  f"{low:>3}/{len(sel):<4} {np.median(ok):>8.3f} {ok.max():>7.3f} "
                  f"{np.mean([r[7] for r in sel]):>6.2f}")
    print("\nper bridge (errors %, '-' missed):")
    for r in rows:
        cells = " ".join("   -  " if np.isnan(x) else f"{x * 100:6.3f}" for x in r[5])
        print(f"{r[0]:>4} {r[1]} span(s) empty {r[6]:4.0%} {'guided' if r[2] else 'free  '} "
              f"{r[3]:<20} {[round(f, 2) for f in r[4]]} {cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
