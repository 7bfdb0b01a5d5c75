"""The span locator over many traffic seeds: how often a healthy hour is named a span, and
how soon a 2 % loss is, by today's call rule (the mixture Bayes factor, ``monitoring/
locator.py``) and side by side by the earlier one (a fixed 3σ improvement of the best one-span
fit over no change, looked at every window).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/locator_seeds.py [--bridge three|unequal]
        [--healthy 20] [--damaged 5] [--loss 0.02] [--minutes 60]

Each recording is made and identified once (``bench/locator_study.py``'s twin: flowing
traffic, 5 vehicles a minute, class-B road, four sensors, traffic-aware identification), its
windows kept in a window history (``io.history``); the locator is then replayed from the
history against baselines fitted on other recordings, as ``monitor --history`` resumes it.
Healthy: ``--healthy`` recordings (seeds 11, 111, 211, 12…16, 301…), split into disjoint
triples of training recordings; each triple's baseline judges every healthy recording not in
it. Damaged: each span's loss on ``--damaged`` seeds (12…), judged against the baseline of
seeds 11, 111, 211. Per rule: healthy hours with any call standing (after the 2-of-3
persistence), calling at the end; per damaged case, the span named, when for good, and any
wrong window. ``--stretch FROM,TO``: the loss over that stretch of each span (m from its left
support) instead of the whole span; ``--healthy 0`` leaves the healthy part out but for the
training seeds.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import types
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import locator_study as study                                            # noqa: E402
from bridge_modal.io.history import read_history                        # noqa: E402
from bridge_modal.monitoring.identifier import IdentifierSettings       # noqa: E402
from bridge_modal.monitoring.locator import SpanTracker                 # noqa: E402
from bridge_modal.offline_monitor import identifier_from_recording, monitor_recording  # noqa

HEALTHY_SEEDS = [11, 111, 211, 12, 13, 14, 15, 16] + list(range(301, 400))
DAMAGED_SEEDS = list(range(12, 40))
TRAINING = (11, 111, 211)


def windows(job) -> tuple:
    """One recording made, identified and judged without a baseline: its window history's
    (start, end, compensated, bare, shapes, positions) per window."""
    layout, seed, span, loss, stretch, minutes, folder = job
    name = f"{layout}_{seed}_{span}_{loss}"
    bag = study.recording(Path(folder) / f"{name}.mcap", minutes, seed, span, loss, layout,
                          stretch)
    s = study.monitor_settings(layout)
    ident = identifier_from_recording([bag], s, window_s=study.WINDOW_S)
    ident = IdentifierSettings({**ident.values, "window_overlap": 0.0, "traffic_aware": True})
    hist = Path(folder) / f"{name}.sqlite"
    monitor_recording([bag], s, ident, max_solve_rate_hz=2.0, history=hist)
    bag.unlink()
    t = read_history(hist)
    rows = []
    for i in range(len(t.end_s)):
        sh = t.shapes[i] if i < len(t.shapes) else None
        rows.append((float(t.start_s[i]), float(t.end_s[i]), t.frequency_hz[i].tolist(),
                     t.bare_hz[i].tolist(), None if sh is None else np.asarray(sh).tolist(),
                     tuple(t.shape_positions_m[i]) if sh is not None else ()))
    return (seed, span, rows)


def fixed_rule(self, null_chi2, fits):
    """The earlier call: the best one-span fit improves on no change by more than 3σ."""
    lbf = self.__class__.located(self, null_chi2, fits)[1]
    return null_chi2 - min(fits)[0] > 9.0, lbf


def baseline_of(recs: list, minutes: float):
    """The baseline of these recordings' windows (``locator_study.training_baseline``)."""
    return study.training_baseline([([w[1] for w in rows], np.array([w[2] for w in rows],
                                                                     float))
                                    for rows in recs], minutes)


def judge(rows: list, base, layout: str, rule: str) -> list:
    """The tracker's estimate per window of ``rows`` against ``base``."""
    s = study.monitor_settings(layout)
    tr = SpanTracker(s.bridge, s.modes)
    if rule == "fixed 3σ" and tr.locator is not None:
        tr.locator.located = types.MethodType(fixed_rule, tr.locator)
    expected = np.full(s.modes, np.nan)
    for j, k in enumerate(base.modes):
        if k <= s.modes:
            expected[k - 1] = base.coefficients[j, 0]
    out = []
    for start, end, comp, bare, shapes, pos in rows:
        out.append(tr.window(start, end, comp, bare, base, expected,
                             None if shapes is None else np.array(shapes, float), pos))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bridge", choices=sorted(study.BRIDGES), default="three")
    ap.add_argument("--healthy", type=int, default=20)
    ap.add_argument("--damaged", type=int, default=5)
    ap.add_argument("--loss", type=float, default=0.02)
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--stretch", default=None, metavar="FROM,TO",
                    help="the loss over this stretch of each span (m from its left support) "
                         "instead of the whole span")
    a = ap.parse_args(argv)
    stretch = None
    if a.stretch:
        lo, hi = (float(x) for x in a.stretch.split(","))
        stretch = (lo, hi)
    healthy = HEALTHY_SEEDS[:max(3, a.healthy)]   # the first three train the damaged cases'
    jobs = [(a.bridge, s, None, 0.0, None) for s in healthy] + [
        (a.bridge, s, span, a.loss, stretch) for span in range(3)
        for s in DAMAGED_SEEDS[:a.damaged]]
    with tempfile.TemporaryDirectory() as folder:
        with ProcessPoolExecutor(a.jobs) as ex:
            made = list(ex.map(windows, [j + (a.minutes, folder) for j in jobs]))
    rec = {(seed, span): rows for seed, span, rows in made}
    triples = [healthy[i:i + 3] for i in range(0, len(healthy) - 2, 3)]
    rules = ("Bayes factor", "fixed 3σ")
    print(f"{a.bridge} bridge, {a.minutes:g} min per recording, windows of "
          f"{study.WINDOW_S:g} s, traffic-aware identification, shapes where identified")
    # The healthy part needs two baselines at least (each judges the others' recordings).
    rules_h = rules if len(triples) >= 2 else ()
    if rules_h:
        print(f"\nhealthy: {len(healthy)} recordings, {len(triples)} baselines of 3, each "
              "judging the recordings it was not fitted on")
        print(f"{'rule':<13} {'recordings':>10} {'any call':>9} {'at the end':>11}   "
              "recordings with a call (baseline's first seed:seed:windows)")
    for rule in rules_h:
        n = ever = end = 0
        which = []
        for tri in triples:
            base = baseline_of([rec[(s, None)] for s in tri], a.minutes)
            for s in healthy:
                if s in tri:
                    continue
                est = judge(rec[(s, None)], base, a.bridge, rule)
                wrong = sum(e.attribution != "none" for e in est)
                n += 1
                ever += wrong > 0
                end += est[-1].attribution != "none"
                if wrong:
                    which.append(f"{tri[0]}:{s}:{wrong}")
        print(f"{rule:<13} {n:>10} {ever:>9} {end:>11}   {' '.join(which)}")
    base = baseline_of([rec[(s, None)] for s in TRAINING], a.minutes)
    where = "" if stretch is None else f" over {stretch[0]:g}…{stretch[1]:g} m"
    print(f"\n−{100 * a.loss:g} % EI of each span{where}, seeds {DAMAGED_SEEDS[:a.damaged]}, against "
          f"the baseline of seeds {list(TRAINING)}: named (one-span size ± σ), named for good "
          "after, wrong windows")
    for rule in rules:
        for span in range(3):
            cells = []
            for s in DAMAGED_SEEDS[:a.damaged]:
                est = judge(rec[(s, span)], base, a.bridge, rule)
                first = math.nan
                for i in range(len(est)):
                    if all(e.attribution == "span" and span in e.spans for e in est[i:]):
                        first = (est[i].end_s - est[0].end_s) / 60 + study.WINDOW_S / 60
                        break
                wrong = sum(e.attribution != "none" and span not in e.spans for e in est)
                e = est[-1]
                named = ",".join(map(str, e.spans)) or e.attribution
                cells.append(f"{named} ({e.one_span_percent:+.2f}±{e.one_span_std_percent:.2f})"
                             f" {'—' if math.isnan(first) else f'{first:.0f} min'}"
                             + (f" wrong {wrong}" if wrong else ""))
            print(f"{rule:<13} span {span}: " + " | ".join(cells))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
