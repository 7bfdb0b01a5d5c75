"""The span locator's cost per window, without shapes (the frequencies alone, as before) and
with the identified shapes at four sensors, side by side in one run.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/locator_bench.py [--windows 60]

Windows of the symmetric three-span bridge with its first span 2 % softer: the exact solver's
frequencies and shapes at 12.5, 33, 47 and 67.5 m with per-window scatter (0.1 % in frequency,
0.5 % of the peak in shape), fed to ``monitoring.locator.SpanTracker.window``. Prints the first
window's cost (the shape basis and its sensitivities are made there), the median and the
largest of the rest (a new lattice point of the exact model), and the exact solves made.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal import solve                                        # noqa: E402
from bridge_modal.core.model import Bridge, Scenario                  # noqa: E402
from bridge_modal.core.results import deflections_at                  # noqa: E402
from bridge_modal.monitoring.locator import SpanTracker               # noqa: E402

THREE = Bridge((25.0, 30.0, 25.0), 7.9586e10, 2.0e4)
SENSORS = (12.5, 33.0, 47.0, 67.5)


def windows(n: int, seed: int = 1) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` windows (frequencies Hz, shapes at SENSORS) of the bridge with span 0 −2 %."""
    ei = list(THREE.flexural_rigidity)
    ei[0] *= 0.98
    r = solve(Scenario(Bridge(THREE.spans, tuple(ei), THREE.mass_per_length)), modes=4,
              n_samples=801)
    f0 = np.array(r.frequencies_hz[:4])
    sh0 = deflections_at(r.modes[:4], SENSORS)
    sh0 = sh0 / np.max(np.abs(sh0), axis=0)
    rng = np.random.default_rng(seed)
    return [(f0 * (1 + rng.normal(0, 1e-3, 4)), sh0 + rng.normal(0, 5e-3, sh0.shape))
            for _ in range(n)]


def run(wins, shapes: bool) -> tuple[np.ndarray, int]:
    """Per-window cost (ms) and the exact solves of the locator's model."""
    bare = np.array(solve(Scenario(THREE), modes=4).frequencies_hz)
    t = SpanTracker(THREE, 4)
    out = []
    for i, (f, sh) in enumerate(wins):
        t0 = time.perf_counter()
        t.window(600.0 * i, 600.0 * (i + 1), f, bare, shapes=sh if shapes else None,
                 positions_m=SENSORS if shapes else ())
        out.append((time.perf_counter() - t0) * 1e3)
    assert t.locator is not None and t.locator.response is not None
    return np.array(out), t.locator.response.solves


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windows", type=int, default=60)
    a = ap.parse_args(argv)
    wins = windows(a.windows)
    print(f"{'locator':<26} {'first (ms)':>10} {'median (ms)':>12} {'max (ms)':>9} "
          f"{'solves':>7}")
    for name, shapes in (("frequencies (before)", False), ("frequencies + shapes", True)):
        ms, solves = run(wins, shapes)
        print(f"{name:<26} {ms[0]:>10.1f} {np.median(ms[1:]):>12.2f} {ms[1:].max():>9.1f} "
              f"{solves:>7}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
