"""Dense traffic: two lanes of trucks whose wheels interleave, and a jam of cars, solved by the
exact solver cold, by the node's re-solve, and by finite elements, side by side in one run.

    .venv/bin/python bench/dense_traffic.py [--repeat 3] [--quick]

In a one-dimensional deck model two lanes share one beam, so the trucks of one lane stand
between the wheels of the other's. Such overlaps once chained the elimination groups of the
count into one dense block the length of the queue (issue 12: 160 trucks took 40 s, a jam of
100 cars ran out of memory). The table gives, for each layout: the vehicles on the deck, the
unknowns and the largest elimination group of the count, the cold solve of the 10 lowest
modes, the node's warm re-solve of the 10 lowest bridge modes (windows around the bare
frequencies, each vehicle moved 0.5 m since the last layout), and the baseline: sparse Hermite
FE with 1 m elements (shift-invert Lanczos, the 10 lowest modes), with its largest relative
difference from the exact roots. The growth curve keeps the traffic density and adds spans:
if the cost is linear in spans + vehicles, ms per vehicle stays flat. Times are the best of
``--repeat`` runs, one thread.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from layouts import CLASSES, moved  # noqa: E402
from solver_bench import best_time as best  # noqa: E402

from bridge_modal import solve  # noqa: E402
from bridge_modal.core.counting import CountingSystem  # noqa: E402
from bridge_modal.core.layout import build_layout  # noqa: E402
from bridge_modal.core.model import Bridge, Scenario, Vehicle  # noqa: E402
from bridge_modal.monitoring import Predictor  # noqa: E402

EI, MASS = 7.9586e10, 2.0e4


def two_lanes(n_spans: int, trucks: int, seed: int = 4) -> Scenario:
    """``trucks`` trucks in two lanes on ``n_spans`` × 30 m, each lane at random positions
    with at least 1.5 m between one truck's rear wheel and the next one's front wheel."""
    rng = np.random.default_rng(seed)
    length = 30.0 * n_spans
    truck = CLASSES["anchor_truck"]
    gap = truck["wheelbase"] + 1.5
    vehicles = []
    for lane in range(2):
        n = trucks // 2 + (lane < trucks % 2)
        free = length - 1.0 - n * gap
        if free < 0:
            raise SystemExit(f"{trucks} trucks do not fit on {n_spans} spans")
        xs = np.sort(rng.uniform(0.0, free, n)) + gap * np.arange(n) + 0.5
        vehicles += [Vehicle(id=f"l{lane}t{i}", x=float(x), **truck) for i, x in enumerate(xs)]
    return Scenario(Bridge((30.0,) * n_spans, EI, MASS), tuple(vehicles))


def jam(cars: int) -> Scenario:
    """``cars`` cars spread evenly over the 25 + 30 + 25 m deck (both lanes standing)."""
    b = Bridge((25.0, 30.0, 25.0), EI, MASS)
    xs = np.linspace(0.3, b.length_m - CLASSES["car"]["wheelbase"] - 0.3, cars)
    return Scenario(b, tuple(Vehicle(id=f"c{i}", x=float(x), **CLASSES["car"])
                             for i, x in enumerate(xs)))


def row(name: str, sc: Scenario, repeat: int, fe: bool = True) -> tuple:
    lay = build_layout(sc)
    cs = CountingSystem(lay)
    t_cold, cold = best(lambda: solve(sc, modes=10), repeat)
    pred = Predictor(sc.bridge, 10)
    pred.predict(moved(sc, -0.5))
    before = pred._last                   # the previous layout's result: the warm start

    def warm():
        pred._last = before
        return pred.predict(sc)
    t_node, _ = best(warm, repeat)
    if fe:
        t_fe, fres = best(lambda: solve(sc, modes=10, method="fe", max_element_length_m=1.0),
                          repeat)
        err = float(np.max(np.abs(fres.omegas_rad_s - cold.omegas_rad_s) / cold.omegas_rad_s))
    else:
        t_fe, err = float("nan"), float("nan")
    return (name, len(lay.vehicles), cs.n_unknowns, cs.max_group_size, t_cold * 1e3,
            t_node * 1e3, t_fe * 1e3, err, cold.count_verified)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="fewer layouts, one repeat")
    args = ap.parse_args()
    repeat = 1 if args.quick else args.repeat
    head = (f"{'layout':<34} {'vehicles':>8} {'unknowns':>8} {'group':>5} {'cold ms':>8} "
            f"{'node ms':>8} {'FE 1 m ms':>9} {'FE err':>8}  proved")

    def show(r):
        print(f"{r[0]:<34} {r[1]:>8d} {r[2]:>8d} {r[3]:>5d} {r[4]:>8.1f} {r[5]:>8.1f} "
              f"{r[6]:>9.1f} {r[7]:>8.1e}  {r[8]}", flush=True)

    print("Dense layouts\n" + head)
    cases = [("two lanes, 160 trucks, 30 x 30 m", two_lanes(30, 160)),
             ("jam of 100 cars, 25+30+25 m", jam(100))]
    if not args.quick:
        cases.insert(1, ("jam of 50 cars, 25+30+25 m", jam(50)))
    for name, sc in cases:
        show(row(name, sc, repeat))

    print("\nGrowth at constant density (two lanes, 16 trucks per 3 spans)\n" + head
          + "  node ms/vehicle")
    spans = (3, 6, 12, 30) if args.quick else (3, 6, 12, 24, 30)
    for n in spans:
        trucks = round(16 * n / 3)
        r = row(f"two lanes, {trucks} trucks, {n} x 30 m", two_lanes(n, trucks), repeat,
                fe=False)
        print(f"{r[0]:<34} {r[1]:>8d} {r[2]:>8d} {r[3]:>5d} {r[4]:>8.1f} {r[5]:>8.1f} "
              f"{'':>9} {'':>8}  {r[8]}  {r[5] / r[1]:.3f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
