"""Speed of the per-window work issue 21 adds, side by side with what it replaces, one run:

* identification of one ten-minute window of five sensors at 100 Hz under flowing traffic,
  model-guided as the node does it: the whole window (before) and the empty deck
  (``oma.identify(use=…)``, now) — the budget is 2 s;
* the span locator's update per window: first order (before) and with Gauss–Newton on the
  exact model (now), on 48 windows of exact shifts of a 4 % loss — the budget is 50 ms.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/traffic_aware_bench.py [--repeat 3]

The recording is unseen bridge 402 (``twin/unseen.py``: two spans, five random sensors,
flowing traffic at 5 vehicles a minute); times are the best of ``--repeat`` (identification)
and the median and maximum over the windows (locator).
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

from traffic_aware_unseen import CLASSES, occupancy  # noqa: E402

from bridge_modal import oma, solve, twin  # noqa: E402
from bridge_modal.core.model import Bridge, Scenario  # noqa: E402
from bridge_modal.core.sensitivity import SpanResponse, ei_sensitivities  # noqa: E402
from bridge_modal.monitoring.locator import SpanLocator  # noqa: E402
from bridge_modal.oma.quiet import quiet_samples  # noqa: E402
from bridge_modal.twin import unseen  # noqa: E402


def identification(repeat: int) -> list[tuple[str, float, int]]:
    run = twin.load_run(unseen.unseen_run(402, "flow", CLASSES))
    resp = twin.simulate(run)
    t = unseen.truth(run)
    fs, acc = run.sample_rate_hz, resp.acceleration_m_s2
    keep = quiet_samples(occupancy(run, resp), fs)
    guide = oma.Guide(t.bare_hz, t.shapes)
    out = []
    for name, use in (("whole window (before)", None), ("empty deck (now)", keep)):
        best, found = np.inf, 0
        for _ in range(repeat):
            t0 = time.perf_counter()
            modes = oma.identify(acc, fs, guide=guide, use=use)
            best = min(best, time.perf_counter() - t0)
            found = sum(1 for m in modes if m.bare_mode is not None)
        out.append((name, best, found))
    return out


def locator() -> list[tuple[str, float, float, int]]:
    b = Bridge((20.0, 34.0, 27.0), (6e10, 9e10, 7e10), (1.8e4, 2.2e4, 2.0e4))
    bare = np.log(solve(Scenario(b), modes=5).frequencies_hz)
    ei = list(b.flexural_rigidity)
    ei[1] *= 0.96
    hurt = np.log(solve(Scenario(Bridge(b.spans, tuple(ei), b.mass_per_length)),
                        modes=5).frequencies_hz)
    S = ei_sensitivities(Scenario(b), 5)
    noise = np.random.default_rng(1).normal(0, 2e-4, (48, 5))
    out = []
    for name, make in (("first order (before)", lambda: SpanLocator(S)),
                       ("Gauss–Newton, exact (now)",
                        lambda: SpanLocator(S, response=SpanResponse(Scenario(b), 5)))):
        loc = make()
        times = []
        for i in range(48):
            t0 = time.perf_counter()
            e = loc.update(600.0 * i, hurt - bare + noise[i], np.full(5, 2e-4))
            times.append(time.perf_counter() - t0)
        out.append((name, float(np.median(times)), float(np.max(times)),
                    e.attribution == "span" and e.spans == (1,)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    print("identification, one 600-s window, 5 sensors at 100 Hz (budget 2 s):")
    print(f"  {'':<26} {'best (s)':>9} {'bare modes found':>17}")
    for name, s, found in identification(a.repeat):
        print(f"  {name:<26} {s:>9.2f} {found:>17}")
    print("span locator, per window, 48 windows of a 4 % loss of span 1 (budget 50 ms):")
    print(f"  {'':<26} {'median (ms)':>11} {'max (ms)':>9} {'span 1 named':>13}")
    for name, med, mx, ok in locator():
        print(f"  {name:<26} {med * 1e3:>11.2f} {mx * 1e3:>9.2f} {'yes' if ok else 'no':>13}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
