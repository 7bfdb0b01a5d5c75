"""Generate the bundled traffic bags (``python bags/make_bags.py [--out DIR]``).

1. ``1_truck_two_span.mcap``: one heavy truck (the paper's vehicle 1, ``paper_truck``) crossing
   the paper's two-span 2 × 20 m bridge at 15 m/s.
2. ``2_mixed_three_span.mcap``: three minutes of mixed traffic (cars, vans, trucks, a convoy of
   three trucks, vehicles in both directions) on the 25 + 30 + 25 m bridge.
3. ``3_mixed_three_span_damaged.mcap``: the same traffic, but the bridge the "measurements" come
   from loses stiffness: the middle span's EI falls linearly by 4 % between 30 s and 120 s and
   stays there.

4. ``4_twin_healthy_three_span.mcap`` and 5. ``5_twin_damaged_three_span.mcap``: what the digital
   twin (``bridge_modal.twin``: time-domain vehicle–bridge interaction, independent of the exact
   solver) records of the three-span bridge, healthy and with the middle span losing 4 % of its
   EI, from the run files ``twin_healthy.yaml`` and ``twin_damaged.yaml`` beside this script:
   accelerometers (``sensor_msgs/Imu``), deck temperature and the traffic topics.

Bags 1–3 hold ``/traffic/vehicle_positions`` (JointState, 10 Hz; 20 Hz in bag 1),
``/traffic/vehicle_parameters`` (DiagnosticArray, one status per vehicle as it appears:
``class`` for vehicles driving towards +x, explicit mirrored keys for those driving towards −x)
and ``/modal/measured_frequencies`` (Float64MultiArray, 1 Hz; 2 Hz in bag 1).

The measured frequencies are SYNTHETIC: the exact loaded frequencies of the "measured" bridge
under the current layout (for each bare mode, the loaded mode carrying its deck shape), with 0.1 % (one sigma) Gaussian scatter and each
mode missed with 5 % probability, as an operational modal analysis pipeline would report them.
The bag metadata record ``bridge_modal`` says so. Everything is seeded: running this again
writes the same messages.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bridge_modal.core.model import Bridge, Scenario, Vehicle  # noqa: E402
from bridge_modal.io.bag import TOPICS, BagWriter  # noqa: E402
from bridge_modal.workflows.node_config import load_monitor_settings  # noqa: E402
from bridge_modal.core.tracking import track  # noqa: E402
from bridge_modal.solver import solve  # noqa: E402
from bridge_modal.traffic import Trip, layout, trip_parameters  # noqa: E402

EPOCH_NS = 1_780_300_800 * 10**9          # 2026-06-01 08:00:00 UTC, the bags' start
NOISE = 1e-3                               # relative scatter of a measured frequency (1 sigma)
MISS = 0.05                                # probability that a mode is not identified
SAMPLES = 81                               # deck points of the shapes used for tracking
BAGS = {
    1: "1_truck_two_span.mcap",
    2: "2_mixed_three_span.mcap",
    3: "3_mixed_three_span_damaged.mcap",
}
TWIN_BAGS = {
    4: ("4_twin_healthy_three_span.mcap", "twin_healthy.yaml"),
    5: ("5_twin_damaged_three_span.mcap", "twin_damaged.yaml"),
}
CONFIGS = {1: "config/two_span_paper.yaml", 2: "config/three_span_paper.yaml",
           3: "config/three_span_paper.yaml"}


def mixed_trips(duration_s: float, seed: int) -> list[Trip]:
    """Poisson arrivals in both directions plus one convoy of three trucks."""
    rng = np.random.default_rng(seed)
    kinds = ["car"] * 6 + ["van"] * 2 + ["anchor_truck", "paper_truck"]
    trips, n = [], 0
    for direction, rate in ((1, 0.25), (-1, 0.2)):         # arrivals per second
        t = float(rng.exponential(1 / rate))
        while t < duration_s - 10.0:
            kind = kinds[int(rng.integers(len(kinds)))]
            speed = float(rng.uniform(11.0, 25.0) if kind in ("car", "van")
                          else rng.uniform(10.0, 18.0))
            n += 1
            trips.append(Trip(f"{kind.split('_')[-1]}-{n:03d}", kind, round(t, 3),
                              round(speed, 2), direction))
            t += float(rng.exponential(1 / rate))
    for i in range(3):                                        # a convoy, 18 m apart at 14 m/s
        trips.append(Trip(f"convoy-{i + 1}", "anchor_truck", 60.0 + i * 18.0 / 14.0, 14.0, 1))
    return sorted(trips, key=lambda tr: (tr.start_s, tr.id))


def scenario_plan(bag: int) -> dict:
    """What bag ``bag`` contains: trips, duration, rates, and the measured bridge over time."""
    settings = load_monitor_settings(ROOT / CONFIGS[bag])
    if bag == 1:
        trips = [Trip("truck-1", "paper_truck", 1.0, 15.0, 1)]
        return dict(settings=settings, trips=trips, duration_s=6.0, layout_hz=20.0,
                    measured_hz=2.0, damage=lambda t: 0.0, seed=1)
    damage = (lambda t: 0.0) if bag == 2 else \
        (lambda t: 0.04 * min(max((t - 30.0) / 90.0, 0.0), 1.0))
    return dict(settings=settings, trips=mixed_trips(180.0, seed=2024), duration_s=180.0,
                layout_hz=10.0, measured_hz=1.0, damage=damage, seed=7 + bag)


def _stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}


def measured_bridge(bridge: Bridge, loss: float) -> Bridge:
    """The bridge the measurements come from: the middle span's EI reduced by ``loss``."""
    ei = list(bridge.flexural_rigidity)
    ei[len(ei) // 2] *= 1.0 - loss
    return Bridge(bridge.spans, tuple(ei), bridge.mass_per_length)


def synthetic_measurement(bridge: Bridge, vehicles: list[Vehicle], modes: int,
                          rng: np.random.Generator) -> list[float]:
    """What an OMA pipeline would report: the exact frequencies (Hz) of the loaded modes that
    carry the deck shapes of the lowest ``modes`` bare modes (the full spectrum, tracked by
    shape), with relative Gaussian scatter ``NOISE``, each mode missed with probability
    ``MISS``."""
    bare = solve(Scenario(bridge), modes=modes, n_samples=SAMPLES)
    top = bare.frequencies_hz[-1] * 1.5
    loaded = solve(Scenario(bridge, tuple(vehicles)), max_frequency_hz=top, n_samples=SAMPLES)
    f = track(bridge, bare.modes, loaded.modes).frequencies_hz
    f = f * (1.0 + NOISE * rng.standard_normal(f.size))
    keep = (rng.random(f.size) >= MISS) & np.isfinite(f)
    return sorted(float(x) for x in f[keep])


def messages(bag: int) -> tuple[list[tuple[str, int, dict]], dict[str, str]]:
    """The messages of bag ``bag`` as (topic, log time ns, message dict) in time order, and
    its metadata."""
    plan = scenario_plan(bag)
    settings, trips = plan["settings"], plan["trips"]
    classes, bridge = settings.classes, settings.bridge
    deck = sum(bridge.spans)
    rng = np.random.default_rng(plan["seed"])
    out: list[tuple[str, int, dict]] = []
    announced: set[str] = set()
    n_layouts = int(round(plan["duration_s"] * plan["layout_hz"]))
    every = int(round(plan["layout_hz"] / plan["measured_hz"]))
    for k in range(n_layouts + 1):
        t = k / plan["layout_hz"]
        t_ns = EPOCH_NS + int(round(t * 1e9))
        now = layout(trips, classes, deck, t)
        new = [trip for trip, _ in now if trip.id not in announced]
        if new:
            status = []
            for trip in new:
                announced.add(trip.id)
                if trip.direction > 0:
                    values = [{"key": "class", "value": trip.vehicle_class}]
                else:
                    values = [{"key": key, "value": repr(float(v))}
                              for key, v in trip_parameters(trip, classes).items()]
                status.append({"level": 0, "name": trip.id, "message": trip.vehicle_class,
                               "hardware_id": "synthetic-traffic", "values": values})
            out.append(("/traffic/vehicle_parameters", t_ns,
                        {"header": {"stamp": _stamp(t_ns), "frame_id": ""}, "status": status}))
        out.append(("/traffic/vehicle_positions", t_ns, {
            "header": {"stamp": _stamp(t_ns), "frame_id": "deck"},
            "name": [trip.id for trip, _ in now],
            "position": [round(x, 4) for _, x in now],
            "velocity": [trip.direction * trip.speed_m_s for trip, _ in now],
            "effort": []}))
        if k % every == 0:
            vehicles = [Vehicle(id=trip.id, x=round(x, 4), **trip_parameters(trip, classes))
                        for trip, x in now]
            f = synthetic_measurement(measured_bridge(bridge, plan["damage"](t)), vehicles,
                                      settings.modes, rng)
            out.append(("/modal/measured_frequencies", t_ns + 1,
                        {"layout": {"dim": [], "data_offset": 0}, "data": f}))
    meta = {"synthetic": "true", "generator": "bags/make_bags.py", "bag": str(bag),
            "config": CONFIGS[bag],
            "measured_frequencies": "synthetic: exact loaded frequencies of the measured bridge, "
                                    f"{NOISE:.1%} Gaussian scatter, {MISS:.0%} missed modes",
            "measured_bridge": ("as modelled" if bag != 3 else
                                "middle span EI reduced linearly by 4 % from 30 s to 120 s")}
    return out, meta


def write(bag: int, path: Path) -> int:
    """Write bag ``bag`` to ``path``; returns the number of messages."""
    msgs, meta = messages(bag)
    with BagWriter(path, metadata={"bridge_modal": meta}) as w:
        for topic, (type_name, qos) in TOPICS.items():
            if topic.startswith("traffic/") or topic == "modal/measured_frequencies":
                w.add_topic("/" + topic, type_name, qos)
        for topic, t_ns, msg in msgs:
            w.write(topic, msg, t_ns)
        return w.message_count


def write_twin(bag: int, path: Path) -> int:
    """Simulate twin bag ``bag`` and write it to ``path``; returns the number of messages."""
    from bridge_modal.workflows.twin_bag import write_twin_bag
    from bridge_modal.twin import load_run, simulate
    run_file = ROOT / "bags" / TWIN_BAGS[bag][1]
    run = load_run(run_file)
    return write_twin_bag(path, run, simulate(run), source=f"bags/{run_file.name}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Generate the bundled traffic bags.")
    parser.add_argument("--out", type=Path, default=ROOT / "bags")
    parser.add_argument("--bag", type=int, choices=sorted(BAGS) + sorted(TWIN_BAGS),
                        action="append")
    args = parser.parse_args(argv)
    for bag in args.bag or sorted(BAGS) + sorted(TWIN_BAGS):
        if bag in TWIN_BAGS:
            path = args.out / TWIN_BAGS[bag][0]
            n = write_twin(bag, path)
        else:
            path = args.out / BAGS[bag]
            n = write(bag, path)
        print(f"{path}: {n} messages, {path.stat().st_size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
