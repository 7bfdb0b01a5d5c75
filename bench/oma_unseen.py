"""Identification on unseen bridges (``bridge_modal/twin/unseen.py``): the share of the
sensor-visible bridge modes found and the spurious modes per bridge, for the defaults, the
model-guided form and the classic single-band SSI, with flowing and parked traffic; and
koma-python's covssi on the same records as the outside oracle (its stable poles, grouped).

    .venv/bin/python bench/oma_unseen.py [--seeds 0:12] [--jobs 2]

Each bridge: a ten-minute twin run at 100 Hz (five sensors), then each method on the same
record. Prints one table (the study in docs/oma.md), the agreement per mode with koma, and,
with --detail, every bridge's misses and spurious modes.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal import oma, twin                     # noqa: E402
from bridge_modal.twin import unseen                   # noqa: E402

CLASSES = str(ROOT / "config" / "vehicle_classes.yaml")
METHODS = ("defaults", "guided", "single band (before)", "koma covssi")
#: koma's settings: lags of one period of the lowest mode sought (0.5 Hz at 100 Hz would be
#: 200 rows × 5 channels, beyond what its SVD does in seconds; 100 rows resolve 1 Hz), orders
#: to 100, its own stability criteria, poles in 0.5…20 Hz with ζ < 10 %.
KOMA_ROWS, KOMA_ORDERS = 100, np.arange(2, 101, 2)


def koma_modes(acc, fs: float) -> list[float]:
    """koma-python's covssi + find_stable_poles; the stable poles grouped where each lies
    within 1 % of the group's first, a group a mode when a quarter of the orders found it
    (frequencies Hz: the groups' medians)."""
    from koma import oma as koma_oma
    lam, phi, order = koma_oma.covssi(acc, fs, KOMA_ROWS, KOMA_ORDERS, showinfo=False)
    lam_s, _p, order_s, _i = koma_oma.find_stable_poles(
        lam, phi, order, 3, stabcrit={"freq": 0.01, "damping": 0.1, "mac": 0.05},
        valid_range={"freq": [2 * np.pi * 0.5, 2 * np.pi * 20.0], "damping": [0, 0.1]})
    f = np.sort(np.abs(lam_s) / (2 * np.pi))
    groups, cur = [], []
    for x in f:
        if cur and x > cur[0] * 1.01:
            groups.append(cur)
            cur = []
        cur.append(x)
    if cur:
        groups.append(cur)
    need = 0.25 * KOMA_ORDERS.size
    return [float(np.median(g)) for g in groups if len(g) >= need]


def identify(method: str, acc, fs: float, t: unseen.Truth):
    if method == "defaults":
        return oma.identify(acc, fs)
    if method == "guided":
        return oma.identify(acc, fs, guide=oma.Guide(t.bare_hz, t.shapes))
    if method == "koma covssi":
        return koma_modes(acc, fs)
    return oma.identify(acc, fs, bands="single", f_min_hz=0.5, f_max_hz=20.0)


def agreement(ours_hz, koma_hz, truth: unseen.Truth) -> list[float]:
    """Per truth mode that both found (within 1.5 %): ours / koma's − 1 (relative)."""
    out = []
    for ft in truth.frequencies_hz:
        a = [f for f in ours_hz if abs(f / ft - 1) <= 0.015]
        b = [f for f in koma_hz if abs(f / ft - 1) <= 0.015]
        if a and b:
            fa = min(a, key=lambda f: abs(f / ft - 1))
            fb = min(b, key=lambda f: abs(f / ft - 1))
            out.append(fa / fb - 1.0)
    return out


def one(job: tuple[int, str]) -> list:
    seed, traffic = job
    run = twin.load_run(unseen.unseen_run(seed, traffic, CLASSES))
    resp = twin.simulate(run)
    t = unseen.truth(run)
    out, found = [], {}
    for method in METHODS:
        t0 = time.perf_counter()
        modes = identify(method, resp.acceleration_m_s2, run.sample_rate_hz, t)
        dt = time.perf_counter() - t0
        found[method] = [m if isinstance(m, float) else m.frequency_hz for m in modes]
        out.append((seed, traffic, method, unseen.score(found[method], t), dt,
                    len(run.bridge.spans)))
    agree = {m: agreement(found[m], found["koma covssi"], t) for m in ("defaults", "guided")}
    return out, agree


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0:12", help="first:last (exclusive)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--detail", action="store_true")
    a = ap.parse_args(argv)
    lo, hi = (int(v) for v in a.seeds.split(":"))
    jobs = [(s, tr) for tr in ("flow", "park") for s in range(lo, hi)]
    with ProcessPoolExecutor(a.jobs) as ex:
        done = list(ex.map(one, jobs))
    rows = [r for rs, _ in done for r in rs]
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
    print("\nagreement with koma on the modes both found (ours / koma − 1):")
    for tr in ("flow", "park"):
        for method in ("defaults", "guided"):
            d = np.abs([x for (rs, ag), job in zip(done, jobs) if job[1] == tr
                        for x in ag[method]])
            print(f"{tr:<8} {method:<10} {d.size:>4} modes: median {np.median(d):.3%}, "
                  f"95th percentile {np.percentile(d, 95):.3%}, max {d.max():.3%}")
    if a.detail:
        for seed, tr, method, s, _, n in rows:
            print(f"{seed:>3} {tr} {n} span(s) {method:<22} {s.found}/{s.sought} missed "
                  f"{[round(f, 2) for f in s.missed_hz]} spurious "
                  f"{[round(f, 2) for f in s.spurious_hz]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
