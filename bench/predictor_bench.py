"""In-process benchmark of one node re-solve: the node's traffic (30 mixed vehicles moving over
the 25 + 30 + 25 m bridge, 50 layouts/s), solved layout after layout the way ``modal_monitor``
does (windows around the bare frequencies, warm start, tracking by shape), with the time split
into its parts, and side by side the baselines on the same layouts: a cold full solve up to the
same frequency and the FE solver.

    .venv/bin/python bench/predictor_bench.py [--layouts 600] [--baseline-every 20]

The traffic is the one ``node_bench.py`` publishes (same seed, classes and speeds).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal.core.counting import CountingSystem  # noqa: E402
from bridge_modal.core.layout import build_layout  # noqa: E402
from bridge_modal.core.mode_shapes import exact_modes  # noqa: E402
from bridge_modal.core.spectrum import find_roots  # noqa: E402
from bridge_modal.workflows.node_config import load_monitor_settings  # noqa: E402
from bridge_modal.monitoring import Predictor, TrafficState  # noqa: E402
from bridge_modal.solver import solve  # noqa: E402

sys.path.insert(0, str(ROOT / "bench"))
from layouts import MIX, node_traffic  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", type=int, default=600, help="layouts, 50 per second of traffic")
    ap.add_argument("--vehicles", type=int, default=30)
    ap.add_argument("--baseline-every", type=int, default=20,
                    help="run the baselines on every N-th layout")
    args = ap.parse_args()

    settings = load_monitor_settings(ROOT / "config" / "three_span_paper.yaml")
    traffic = TrafficState(settings.bridge, settings.classes, settings.default_vehicle_class)
    ids, layout_at = node_traffic(args.vehicles)
    for i, vid in enumerate(ids):
        traffic.update_parameters(vid, {"class": MIX[i % len(MIX)]})
    scenarios = [traffic.scenario(ids, list(layout_at(k / 50.0))) for k in range(args.layouts)]
    predictor = Predictor(settings.bridge, settings.modes)
    windows = [(2 * math.pi * a, 2 * math.pi * b) for a, b in predictor.windows_hz]
    predictor.predict(scenarios[0])

    total, parts, answers = [], {k: [] for k in ("layout", "index", "roots", "shapes",
                                                 "track")}, []
    for sc in scenarios:
        guesses = predictor._last.omegas_rad_s if predictor._last is not None else None
        t0 = time.perf_counter()
        answer, _ = predictor.predict(sc)
        total.append(time.perf_counter() - t0)
        answers.append(answer)
        # The same steps once more, timed one by one (same warm start; the node's path).
        t = [time.perf_counter()]
        lay = build_layout(sc)
        t.append(time.perf_counter())
        cs = CountingSystem(lay)
        t.append(time.perf_counter())
        roots = find_roots(cs.evaluate, windows=windows, guesses=guesses,
                           avoid=cs.vehicle_poles_rad_s, isolate=cs.isolate)
        t.append(time.perf_counter())
        modes, _ = exact_modes(lay, cs, roots.omegas, roots.multiplicity, predictor.SAMPLES)
        t.append(time.perf_counter())
        predictor._tracker.match(modes)
        t.append(time.perf_counter())
        for name, a, b in zip(parts, t[:-1], t[1:]):
            parts[name].append(b - a)

    top = predictor.bare_hz[-1] * 1.3
    cold, fe, diff = [], [], 0.0
    for k in range(0, len(scenarios), args.baseline_every):
        t0 = time.perf_counter()
        r = solve(scenarios[k], max_frequency_hz=top, n_samples=predictor.SAMPLES)
        cold.append(time.perf_counter() - t0)
        f = predictor._tracker.match(r.modes).frequencies_hz
        diff = max(diff, float(np.max(np.abs(np.sort(f) / np.array(answers[k]) - 1))))
        t0 = time.perf_counter()
        solve(scenarios[k], max_frequency_hz=top, method="fe", max_element_length_m=0.5,
              n_samples=predictor.SAMPLES)
        fe.append(time.perf_counter() - t0)

    ms = lambda v: np.asarray(v) * 1e3  # noqa: E731
    on_deck = np.mean([len(build_layout(sc).vehicles) for sc in scenarios[::50]])
    print(f"{args.layouts} layouts of {args.vehicles} vehicles ({on_deck:.0f} on the deck on "
          f"average), 25 + 30 + 25 m, {settings.modes} modes\n")
    print("| solve | mean (ms) | p50 (ms) | p99 (ms) |")
    print("|---|---|---|---|")
    tot = ms(total)
    print(f"| node re-solve (windows, warm, tracked) | {tot.mean():.2f} | "
          f"{np.percentile(tot, 50):.2f} | {np.percentile(tot, 99):.2f} |")
    for name, label in (("layout", "  layout (sections, wheel nodes)"),
                        ("index", "  index maps of the counting system"),
                        ("roots", "  roots: count, isolate, polish, verify"),
                        ("shapes", "  mode shapes for tracking"),
                        ("track", "  tracking by shape")):
        v = ms(parts[name])
        print(f"| {label} | {v.mean():.2f} | {np.percentile(v, 50):.2f} | "
              f"{np.percentile(v, 99):.2f} |")
    for name, v in (("baseline: cold full solve to the same frequency", cold),
                    ("baseline: FE, 0.5 m elements, same frequency", fe)):
        v = ms(v)
        print(f"| {name} (every {args.baseline_every}th layout) | {v.mean():.2f} | "
              f"{np.percentile(v, 50):.2f} | {np.percentile(v, 99):.2f} |")
    print(f"\nnode answer vs cold full solve: max rel. diff. {diff:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
