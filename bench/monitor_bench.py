"""``bridge-modal monitor`` on one hour of five accelerometers at 100 Hz under flowing traffic
(the issue's target: judged in ≤ 60 s on this machine), with the node's solve-rate cap and with
two solves a second, side by side; and the reading alone (the floor), with our chunk reader
and with mcap's own reader (what `read_bag` used before), in the same run.

    .venv/bin/python bench/monitor_bench.py [--minutes 60]

The recording (a twin run of the bundled three-span bridge) is written once to out/bench/.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal import twin                                        # noqa: E402
from bridge_modal.io.bag import imu_sample                            # noqa: E402
from bridge_modal.workflows.node_config import load_monitor_settings         # noqa: E402
from bridge_modal.workflows.twin_bag import write_twin_bag                   # noqa: E402
from bridge_modal.offline_monitor import (_merged, identifier_from_recording,  # noqa: E402
                                          monitor_recording)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    a = ap.parse_args(argv)
    path = ROOT / "out" / "bench" / f"monitor_{a.minutes:g}min.mcap"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        run = twin.load_run(dict(
            bridge=dict(spans=[25.0, 30.0, 25.0], flexural_rigidity=7.9586e10,
                        mass_per_length=2.0e4),
            vehicle_classes=str(ROOT / "config" / "vehicle_classes.yaml"),
            traffic=dict(vehicles_per_minute=5.0, classes=dict(car=0.6, van=0.25,
                                                               anchor_truck=0.15),
                         speed_m_s=[12.0, 25.0], directions="both"),
            sensors=[dict(name=f"a{i}", x=x) for i, x in
                     enumerate([8.0, 20.0, 37.0, 52.0, 71.0])],
            duration_s=60.0 * a.minutes, sample_rate_hz=100.0, damping_ratio=0.015,
            roughness="B", ambient="default", temperature=12.0, seed=3,
            noise={"acceleration_m_s2_per_sqrt_hz": 2e-5}))
        t0 = time.perf_counter()
        n = write_twin_bag(path, run, twin.simulate(run))
        print(f"wrote {path} ({n} messages) in {time.perf_counter() - t0:.1f} s")
    settings = load_monitor_settings(ROOT / "config" / "three_span_paper.yaml")
    ident = identifier_from_recording([path], settings)
    t0 = time.perf_counter()
    count = 0
    for m in _merged([path], None):
        count += 1
        if m.type_name == "sensor_msgs/msg/Imu":
            imu_sample(m.data)
    read_s = time.perf_counter() - t0
    from mcap.reader import make_reader
    t0 = time.perf_counter()
    with open(path, "rb") as fh:
        for _s, c, m in make_reader(fh).iter_messages(log_time_order=True):
            if c.topic.startswith("/sensors"):
                imu_sample(m.data)
    mcap_s = time.perf_counter() - t0
    print(f"{a.minutes:g} min, 5 sensors at 100 Hz, {count} messages, windows of "
          f"{ident.window_s:g} s")
    print(f"{'what':<42} {'s':>7} {'windows':>8} {'ERROR share':>12}")
    print(f"{'reading the bag alone, mcap reader (before)':<42} {mcap_s:>7.1f}")
    print(f"{'reading the bag alone (read_bag)':<42} {read_s:>7.1f}")
    for label, rate in ((f"monitor, node's cap ({settings.max_solve_rate_hz:g} solves/s)", None),
                        ("monitor, --max-solve-rate 2", 2.0)):
        t0 = time.perf_counter()
        r = monitor_recording([path], settings, ident, max_solve_rate_hz=rate)
        dt = time.perf_counter() - t0
        c = r.level_counts()
        graded = c["OK"] + c["WARN"] + c["ERROR"]
        print(f"{label:<42} {dt:>7.1f} {r.windows:>8} "
              f"{c['ERROR'] / max(graded, 1):>12.1%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
