"""Identification on unseen bridges (``bridge_modal/twin/unseen.py``): the share of the
sensor-visible bridge modes found and the spurious modes per bridge, for the defaults, the
model-guided form and the classic single-band SSI, with flowing and parked traffic.

    .venv/bin/python bench/oma_unseen.py [--seeds 0:12] [--jobs 2]

Each bridge: a ten-minute twin run at 100 Hz (five sensors), then each method on the same
record. Prints one table (the study in docs/oma.md) and, with --detail, every bridge's misses
and spurious modes.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal import oma, twin                     # noqa: E402
from bridge_modal.twin import unseen                   # noqa: E402

CLASSES = str(ROOT / "config" / "vehicle_classes.yaml")
METHODS = ("defaults", "guided", "single band (before)")


def identify(method: str, acc, fs: float, t: unseen.Truth):
    if method == "defaults":
        return oma.identify(acc, fs)
    if method == "guided":
        return oma.identify(acc, fs, guide=oma.Guide(t.bare_hz, t.shapes))
    return oma.identify(acc, fs, bands="single", f_min_hz=0.5, f_max_hz=20.0)


def one(job: tuple[int, str]) -> list:
    seed, traffic = job
    run = twin.load_run(unseen.unseen_run(seed, traffic, CLASSES))
    resp = twin.simulate(run)
    t = unseen.truth(run)
    out = []
    for method in METHODS:
        t0 = time.perf_counter()
        modes = identify(method, resp.acceleration_m_s2, run.sample_rate_hz, t)
        dt = time.perf_counter() - t0
        out.append((seed, traffic, method, unseen.score([m.frequency_hz for m in modes], t), dt,
                    len(run.bridge.spans)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0:12", help="first:last (exclusive)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--detail", action="store_true")
    a = ap.parse_args(argv)
    lo, hi = (int(v) for v in a.seeds.split(":"))
    jobs = [(s, tr) for tr in ("flow", "park") for s in range(lo, hi)]
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = [r for rs in ex.map(one, jobs) for r in rs]
    print(f"unseen bridges {lo}…{hi - 1}: found = sensor-visible bridge modes within 1.5 %; "
          "spurious = near no bridge or vehicle frequency (3 %)")
    print(f"{'traffic':<8} {'method':<22} {'found':>12} {'share':>7} {'spurious':>9} "
          f"{'worst':>6} {'s/record':>9}")
    for tr in ("flow", "park"):
        for method in METHODS:
            sel = [r for r in rows if r[1] == tr and r[2] == method]
            sc = [r[3] for r in sel]
            found, sought = sum(s.found for s in sc), sum(s.sought for s in sc)
            spur = [s.spurious for s in sc]
            print(f"{tr:<8} {method:<22} {found:>5} / {sought:<4} {found / sought:>7.1%} "
                  f"{sum(spur) / len(spur):>9.2f} {max(spur):>6} "
                  f"{sum(r[4] for r in sel) / len(sel):>9.2f}")
    if a.detail:
        for seed, tr, method, s, _, n in rows:
            print(f"{seed:>3} {tr} {n} span(s) {method:<22} {s.found}/{s.sought} missed "
                  f"{[round(f, 2) for f in s.missed_hz]} spurious "
                  f"{[round(f, 2) for f in s.spurious_hz]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
