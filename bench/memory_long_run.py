"""Memory over a long run: the monitor's state under months of traffic with a new vehicle id
for every vehicle, as a highway bridge sees it.

    .venv/bin/python bench/memory_long_run.py [--days 60] [--vehicles-per-day 10000]
                                              [--layout-period 10]

The node's per-message work on its state, in simulated time: every vehicle is announced once
(its class) as it arrives, crosses in 30 s, and each layout lists the vehicles on the deck;
every layout becomes a prediction in the window history, every minute a measured array is
paired with the 10-minute window before it, and every five minutes a temperature arrives. The
solve itself is replaced by one fixed result (it allocates per call and frees; it is measured
in bench/predictor_bench.py), so months run in a minute or two.

Two runs side by side, each in a fresh process (a process's resident set rarely shrinks, so
sharing one would hide growth): the node as shipped (a vehicle not seen for an hour is
forgotten) and the baseline that keeps every vehicle ever announced (the behaviour before
issue 13). The table gives, every few simulated days, the vehicles announced so far, those
still held, the predictions held, and the resident set (VmRSS, MiB).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DAY = 86400.0
CROSSING_S = 30.0


def rss_mib() -> float:
    """This process's resident set size (MiB), from /proc."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return math.nan


def run(days: float, per_day: int, period_s: float, forget_s: float, samples: int) -> list:
    """One long run in this process; rows (day, announced, held, predictions, RSS MiB)."""
    from bridge_modal.core.model import Bridge
    from bridge_modal.io.scenario import load_vehicle_classes
    from bridge_modal.monitoring import MeasurementState, MonitorSettings, Prediction, Predictor
    from bridge_modal.monitoring.traffic import TrafficState

    settings = MonitorSettings({"bridge.spans": [25.0, 30.0, 25.0],
                                "bridge.flexural_rigidity": [1e11],
                                "bridge.mass_per_length": [1e4], "modes": 3,
                                "vehicle_classes_file": str(ROOT / "config" /
                                                            "vehicle_classes.yaml"),
                                "measurement_window_s": 600.0})
    bridge: Bridge = settings.bridge
    classes = load_vehicle_classes(ROOT / "config" / "vehicle_classes.yaml")
    kinds = sorted(classes)
    traffic = TrafficState(bridge, classes, "", settings.position_tolerance_m,
                           forget_after_s=forget_s)
    if not math.isfinite(forget_s):
        # The baseline as it was before forgetting existed: no pruning pass at all (a pass
        # that finds nothing to forget still walks every vehicle ever seen).
        traffic._forget = lambda now_s: None
    meas = MeasurementState(settings)
    predictor = Predictor(bridge, settings.modes)
    predicted, result = predictor.predict(traffic.scenario([], [], 0.0))
    gap_s = DAY / per_day
    end_s = days * DAY
    every_s = end_s / samples
    rows = []
    announced = 0
    next_arrival, next_sample = 0.0, every_s
    on_deck: list[tuple[str, float]] = []          # (id, arrival s)
    t = 0.0
    while t <= end_s:
        while next_arrival <= t:
            vid = f"v{announced}"
            traffic.update_parameters(vid, {"class": kinds[announced % len(kinds)]}, t)
            on_deck.append((vid, next_arrival))
            announced += 1
            next_arrival += gap_s
        on_deck = [(v, a) for v, a in on_deck if t - a < CROSSING_S]
        names = [v for v, _ in on_deck]
        xs = [bridge.length_m * (t - a) / CROSSING_S for _, a in on_deck]
        scenario = traffic.scenario(names, xs, t)
        traffic.mark_solved(scenario)
        meas.solved(Prediction(int(round(t * 1e9)), predicted, predictor.bare_hz, result, 0.0))
        if t % 60.0 < period_s:
            meas.plain(predicted, t, t, None, solve_pending=False)
        if t % 300.0 < period_s:
            meas.temperature(t, 10.0 + 8.0 * math.sin(2 * math.pi * t / DAY))
        if t >= next_sample:
            rows.append((t / DAY, announced, len(traffic.params), len(meas.windows.history),
                         rss_mib()))
            next_sample += every_s
        t += period_s
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--days", type=float, default=60.0)
    ap.add_argument("--vehicles-per-day", type=int, default=10_000)
    ap.add_argument("--layout-period", type=float, default=10.0, help="s between layouts")
    ap.add_argument("--samples", type=int, default=6)
    ap.add_argument("--child", choices=("forget", "keep"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        forget = 3600.0 if args.child == "forget" else math.inf
        print(json.dumps(run(args.days, args.vehicles_per_day, args.layout_period, forget,
                             args.samples)))
        return 0
    results = {}
    for mode in ("forget", "keep"):
        out = subprocess.run([sys.executable, __file__, "--child", mode, "--days",
                              str(args.days), "--vehicles-per-day", str(args.vehicles_per_day),
                              "--layout-period", str(args.layout_period), "--samples",
                              str(args.samples)], capture_output=True, text=True, check=True)
        results[mode] = json.loads(out.stdout)
    print(f"{args.days:g} simulated days, {args.vehicles_per_day} new vehicle ids a day, a "
          f"layout every {args.layout_period:g} s\n")
    print(f"{'day':>6} {'announced':>10} | {'as shipped: held':>16} {'predictions':>11} "
          f"{'RSS MiB':>8} | {'keep-all: held':>14} {'RSS MiB':>8}")
    for a, b in zip(results["forget"], results["keep"]):
        print(f"{a[0]:6.1f} {a[1]:10d} | {a[2]:16d} {a[3]:11d} {a[4]:8.1f} | {b[2]:14d} "
              f"{b[4]:8.1f}")
    fa, fb = results["forget"], results["keep"]
    print(f"\nRSS growth from the first sample to the last: as shipped "
          f"{fa[-1][4] - fa[0][4]:+.1f} MiB, keep-all {fb[-1][4] - fb[0][4]:+.1f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
