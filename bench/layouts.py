"""The benchmark layouts (issue: 2 × 20 m with one vehicle; 25 + 30 + 25 m with 10 vehicles;
20 × 40 m with 100 vehicles), built deterministically from the vehicle classes in config/."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal.core.model import Bridge, Scenario, Vehicle  # noqa: E402
from bridge_modal.io.scenario import load_scenario, load_vehicle_classes  # noqa: E402

CLASSES = load_vehicle_classes(ROOT / "config" / "vehicle_classes.yaml")
MIX = ("car", "car", "van", "anchor_truck", "car", "paper_truck")


def traffic(bridge: Bridge, n: int, seed: int, mix=MIX) -> Scenario:
    """n vehicles of mixed classes spread along the deck (seeded, reproducible)."""
    rng = np.random.default_rng(seed)
    length = bridge.length_m
    slots = np.sort(rng.uniform(0.0, length - 6.0, n))
    vs = [Vehicle(id=f"v{i}", x=float(x), **CLASSES[mix[i % len(mix)]])
          for i, x in enumerate(slots)]
    return Scenario(bridge, tuple(vs))


def moved(sc: Scenario, dx: float) -> Scenario:
    """Every vehicle moved by dx (m)."""
    return sc.with_vehicles([v.moved_to(v.x + dx) for v in sc.vehicles])


def layouts() -> list[tuple[str, Scenario, int]]:
    """(name, scenario, modes) of the three benchmark layouts and the worst case."""
    two = load_scenario(ROOT / "examples" / "two_span_paper.yaml")
    three = Bridge((25.0, 30.0, 25.0), 7.9586e10, 2.0e4)
    twenty = Bridge((40.0,) * 20, 1.0e11, 1.0e4)
    identical = Scenario(twenty, tuple(Vehicle(id=f"t{i}", x=3.0 + 8.0 * i,
                                               **CLASSES["anchor_truck"]) for i in range(100)))
    return [
        ("2 x 20 m, 1 vehicle", two, 20),
        ("25+30+25 m, 10 vehicles", traffic(three, 10, seed=1), 20),
        ("20 x 40 m, 100 vehicles", traffic(twenty, 100, seed=2), 50),
        ("20 x 40 m, 100 identical trucks", identical, 50),
    ]


#: Vehicle classes of the benchmark traffic, vehicle i of class MIX[i % len(MIX)].
MIX = ("car", "car", "van", "car", "anchor_truck", "car")


def node_traffic(n: int, seed: int = 3) -> tuple[list[str], Callable[[float], np.ndarray]]:
    """The benchmark traffic: ids, and x of wheel 1 of each (m) at time t (s). Vehicles drive
    at 12–25 m/s in both directions round a 100 m loop from −10 to 90 m, so some are always
    off the 80 m deck."""
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-10.0, 90.0, n)
    speed = rng.uniform(12.0, 25.0, n) * rng.choice([-1.0, 1.0], n)

    def layout(t: float) -> np.ndarray:
        return (x0 + speed * t + 10.0) % 100.0 - 10.0

    return [f"v{i}" for i in range(n)], layout
