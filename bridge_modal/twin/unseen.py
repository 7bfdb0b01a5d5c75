"""Unseen bridges from a seed, and how well an identification did on them.

Validation on the bridges the project was tuned on proves little; these are drawn at random:
1–4 spans of 18–55 m each, EI 10^10.3…10^11.3 N·m² and m 1–3·10⁴ kg/m per span, five sensors
at random deck positions (not at the supports), 100 Hz, ten minutes, class-B road, 1.5 %
damping, and either flowing traffic (5 vehicles a minute of cars, vans and trucks, both
directions) or 1–3 vehicles parked at random places.

The truth is the exact solver's: the bridge-dominated modes below ``f_max_hz`` that the sensors
see (deck shape at some sensor ≥ 0.15 of its peak) — the bare frequency under flowing traffic
(a passing vehicle moves it by a fraction of a per cent on average), the loaded counterpart
of each bare mode with parked vehicles. :func:`score` counts a truth found when an identified
mode lies within ``match`` (1.5 %) of it, and an identified mode spurious when it lies within
3 % of no bridge mode (bare or loaded, seen or not) and of no rigid-ground frequency of a
vehicle class on the road.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from bridge_modal.core.model import Bridge, Scenario, Vehicle
from bridge_modal.core.results import deflections_at
from bridge_modal.core.tracking import Tracker
from bridge_modal.core.vehicle import rigid_ground_frequencies
from bridge_modal.solver import solve

CLASSES = ("car", "van", "anchor_truck")
SENSORS = 5
SAMPLE_RATE_HZ = 100.0
DURATION_S = 600.0


@dataclass(frozen=True)
class Truth:
    """What an identification should find on one unseen bridge.

    Attributes:
        frequencies_hz: the sensor-visible bridge modes below the limit (Hz), ascending.
        modes: their bare-mode numbers (1-based).
        bridge_hz: every bridge mode below 1.5 × the limit, bare and loaded (Hz).
        vehicle_hz: the rigid-ground frequencies of the vehicle classes on the road (Hz).
        shapes: the bare deck shapes of the visible modes at the sensors, (sensors, modes).
        bare_hz: the bare frequencies of the visible modes (Hz).
    """

    frequencies_hz: tuple[float, ...]
    modes: tuple[int, ...]
    bridge_hz: tuple[float, ...]
    vehicle_hz: tuple[float, ...]
    shapes: np.ndarray
    bare_hz: tuple[float, ...]


def unseen_run(seed: int, traffic: str, classes_file: str, *,
               duration_s: float = DURATION_S) -> dict:
    """A twin run mapping (``twin.load_run`` takes it) of unseen bridge ``seed`` with
    ``traffic`` "flow" or "park"; ``classes_file``: the vehicle classes YAML."""
    if traffic not in ("flow", "park"):
        raise ValueError(f"traffic: expected 'flow' or 'park', got {traffic!r}")
    rng = np.random.default_rng(10_000 + seed)
    n = int(rng.integers(1, 5))
    spans = [float(round(rng.uniform(18.0, 55.0), 1)) for _ in range(n)]
    ei = [float(10 ** rng.uniform(10.3, 11.3)) for _ in range(n)]
    m = [float(round(rng.uniform(1.0e4, 3.0e4), -2)) for _ in range(n)]
    deck = sum(spans)
    supports = np.cumsum([0.0] + spans)
    xs: list[float] = []
    while len(xs) < SENSORS:
        x = float(round(rng.uniform(0.03, 0.97) * deck, 2))
        if np.min(np.abs(supports - x)) > 0.05 * min(spans) and \
                all(abs(x - y) > 1.0 for y in xs):
            xs.append(x)
    run = {"description": f"unseen bridge {seed} ({traffic})",
           "bridge": {"spans": spans, "flexural_rigidity": ei, "mass_per_length": m},
           "vehicle_classes": classes_file,
           "sensors": [{"name": f"s{k}", "x": x} for k, x in enumerate(sorted(xs))],
           "duration_s": float(duration_s), "sample_rate_hz": SAMPLE_RATE_HZ,
           "damping_ratio": 0.015, "roughness": "B", "ambient": "default",
           "noise": {"acceleration_m_s2_per_sqrt_hz": 2.0e-5}, "seed": 500 + seed}
    if traffic == "flow":
        run["traffic"] = {"vehicles_per_minute": 5.0,
                          "classes": {"car": 0.6, "van": 0.25, "anchor_truck": 0.15},
                          "speed_m_s": [12.0, 25.0], "directions": "both"}
    else:
        k = int(rng.integers(1, 4))
        run["vehicles"] = [{"id": f"p{j}", "x": float(round(rng.uniform(0.05, 0.9) * deck, 1)),
                            "speed_m_s": 0.0, "class": str(rng.choice(CLASSES))}
                           for j in range(k)]
    return run


def truth(run, f_max_hz: float = 20.0, visible: float = 0.15) -> Truth:
    """The :class:`Truth` of a loaded :class:`~bridge_modal.twin.run.TwinRun` (its bridge,
    sensors, parked vehicles and vehicle classes)."""
    bridge: Bridge = run.bridge
    bare = solve(Scenario(bridge), max_frequency_hz=1.5 * f_max_hz, n_samples=2001)
    shapes = deflections_at(bare.modes, [s.x_m for s in run.sensors])
    freqs = np.array(bare.frequencies_hz)
    bridge_hz = list(freqs)
    parked = [v for v in run.vehicles if v.speed_m_s == 0.0]
    if parked:
        loaded = solve(Scenario(bridge, tuple(v.vehicle for v in parked)),
                       max_frequency_hz=2.0 * f_max_hz, n_samples=2001)
        t = Tracker(bridge, bare.modes).match(loaded.modes)
        freqs = np.array(t.frequencies_hz[:freqs.size])
        bridge_hz += list(loaded.frequencies_hz)
    peak = np.max(np.abs(shapes), axis=0)
    keep = [k for k in range(len(bare.modes)) if freqs[k] <= f_max_hz and peak[k] >= visible]
    veh: set[float] = set()
    for name in CLASSES:
        veh.update(float(w) / (2 * math.pi)          # rad/s → Hz
                   for w in rigid_ground_frequencies(_vehicle(run.classes[name])))
    return Truth(tuple(float(freqs[k]) for k in keep), tuple(k + 1 for k in keep),
                 tuple(sorted(float(f) for f in bridge_hz)), tuple(sorted(veh)),
                 shapes[:, keep], tuple(float(bare.frequencies_hz[k]) for k in keep))


def _vehicle(p: Mapping[str, float]) -> Vehicle:
    return Vehicle("class", 0.0, **{k: float(v) for k, v in p.items()})


@dataclass(frozen=True)
class Score:
    """Found / sought bridge modes and spurious identified modes of one identification."""

    found: int
    sought: int
    spurious: int
    missed_hz: tuple[float, ...]
    spurious_hz: tuple[float, ...]


def score(identified_hz: Sequence[float], t: Truth, *, match: float = 0.015,
          near: float = 0.03, f_max_hz: float = 20.5) -> Score:
    """Score identified frequencies (Hz) against the truth (see the module doc)."""
    f = np.asarray(sorted(identified_hz), float)
    found, missed = 0, []
    for ft in t.frequencies_hz:
        if f.size and np.min(np.abs(f / ft - 1.0)) <= match:
            found += 1
        else:
            missed.append(ft)
    ref = np.array(list(t.bridge_hz) + list(t.vehicle_hz))
    spur = [float(x) for x in f if x <= f_max_hz and
            (ref.size == 0 or np.min(np.abs(x / ref - 1.0)) > near)]
    return Score(found, len(t.frequencies_hz), len(spur), tuple(missed), tuple(spur))


def share(scores: Sequence[Score]) -> float:
    """Found over sought, summed (NaN when nothing was sought)."""
    sought = sum(s.sought for s in scores)
    return sum(s.found for s in scores) / sought if sought else math.nan
