"""Sweep benchmark: one vehicle moved statically across the paper's two-span 2 × 20 m bridge,
first bridge frequency at each position (the paper's Fig. 9 study), side by side:

    .venv/bin/python bench/sweep_bench.py [--positions 1000]

(a) baseline: a cold full solve at every position (every mode up to 1.5 × the bare first
    frequency, proved by the count) and its first bridge-dominated mode;
(b) sweep:    ``bridge_modal.studies.sweep`` — one window around the bare first frequency,
    warm-started from the neighbouring position, tracked by shape; with 1 and 2 processes.

Agreement is the largest relative difference between (a) and (b).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bridge_modal import load_scenario, solve  # noqa: E402
from bridge_modal.core.model import Scenario  # noqa: E402
from bridge_modal.studies import sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--positions", type=int, default=1000)
    args = parser.parse_args()
    sc = load_scenario(ROOT / "examples" / "paper_vehicles_table4.yaml")
    truck = next(v for v in sc.vehicles if v.id == "vehicle-1")
    sc = sc.with_vehicles([truck])            # the others of the file would stay as traffic
    xs = np.linspace(-4.0, 40.0, args.positions)
    top = solve(Scenario(sc.bridge), modes=1).frequencies_hz[0] * 1.5

    t0 = time.perf_counter()
    base = np.array([solve(Scenario(sc.bridge, (truck.moved_to(x),)), max_frequency_hz=top)
                     .bridge_modes[0].omega_rad_s for x in xs])
    t_base = time.perf_counter() - t0
    rows = [("baseline: cold full solve per position", t_base, 0.0)]
    for jobs in (1, 2):
        t0 = time.perf_counter()
        pts = sweep(sc, ["vehicle-1"], xs, jobs=jobs)
        t = time.perf_counter() - t0
        got = np.array([p.omega_rad_s for p in pts])
        rows.append((f"sweep, warm windows, {jobs} process(es)", t,
                     float(np.max(np.abs(got / base - 1)))))
    print(f"{args.positions} positions of the paper's vehicle 1 on 2 × 20 m "
          f"({os.cpu_count()} cores)\n")
    print("| method | total (s) | per position (ms) | speed-up | max rel. diff. |")
    print("|---|---|---|---|---|")
    for name, t, diff in rows:
        print(f"| {name} | {t:.2f} | {t / args.positions * 1e3:.2f} | {t_base / t:.1f}× | "
              f"{diff:.1e} |")


if __name__ == "__main__":
    main()
