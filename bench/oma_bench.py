"""OMA benchmark: one 10-minute window of 5 accelerometers at 200 Hz from the twin (the
25 + 30 + 25 m bridge under traffic), identified by our pipeline and, on the same data, by
koma-python's covssi + find_stable_poles (the baseline), side by side in one run.

    .venv/bin/python bench/oma_bench.py [--repeat 3]

Both decimate to 50 Hz first (ours does it inside ``identify``; koma gets the same decimated
data), use 40 block rows and orders 2…60. Ours includes the six-block batch-means
uncertainty (seven SSI runs in all); koma's time is one SSI run and its stabilisation.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from twin_bench import run_dict, traffic  # noqa: E402

from bridge_modal import oma, twin  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    resp = twin.simulate(twin.load_run(run_dict(10.0, traffic(30, 10.0))))
    acc = resp.acceleration_m_s2
    best = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        modes = oma.identify(acc, 200.0, f_max_hz=20.0, block_rows=40, max_order=60)
        best = min(best, time.perf_counter() - t0)
    print(f"window: {acc.shape[0]} samples × {acc.shape[1]} channels at 200 Hz (10 min), "
          f"{len(resp.vehicles)} vehicles crossing")
    print()
    print(f"{'method':<44}{'time (s)':>10}{'modes':>7}")
    print(f"{'bridge_modal.oma.identify (with uncertainty)':<44}{best:>10.3f}{len(modes):>7}")
    try:
        from koma import oma as koma_oma
    except ImportError:
        print("koma-python not installed: no baseline")
        return 0
    y = scipy.signal.decimate(acc - acc.mean(axis=0), 4, axis=0, zero_phase=True)
    kb = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        lam, phi, orders = koma_oma.covssi(y, 50.0, 40, np.arange(2, 61, 2), showinfo=False)
        lam_s, *_ = koma_oma.find_stable_poles(
            lam, phi, orders, 3, stabcrit={"freq": 0.01, "damping": 0.1, "mac": 0.05},
            valid_range={"freq": [2 * np.pi * 0.3, 2 * np.pi * 20.0], "damping": [0, 0.15]})
        kb = min(kb, time.perf_counter() - t0)
    print(f"{'koma-python covssi + find_stable_poles':<44}{kb:>10.3f}{'':>7}")
    print()
    print("identified (Hz):", ", ".join(f"{m.frequency_hz:.3f} ± {m.frequency_std_hz:.3f}"
                                       for m in modes))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
