"""Random traffic for a twin run: Poisson arrivals of vehicle classes in one or both directions.

Each vehicle arrives at the start of its approach (``ENTRY_M`` before the deck) at its arrival
time and keeps its speed. Arrivals in one direction keep a minimum headway, so that a vehicle
does not start inside the one ahead. Seeded: the same spec and seed give the same vehicles.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from bridge_modal.core.model import Vehicle
from bridge_modal.errors import BridgeModalError
from bridge_modal.traffic import mirrored
from bridge_modal.twin.checks import (MAX_RUN_VEHICLES, MAX_SPEED_M_S, MAX_VEHICLES_PER_MINUTE,
                                      as_mapping, check_keys, number)

#: Where a generated vehicle's front is at its arrival time (m before the deck).
ENTRY_M = 30.0
#: Minimum time between two arrivals in one direction (s).
MIN_HEADWAY_S = 2.0
KEYS = ("vehicles_per_minute", "classes", "speed_m_s", "directions", "start_s", "end_s")


def random_traffic(spec: Any, classes: Mapping[str, Mapping[str, float]], deck_m: float,
                   duration_s: float, seed: int) -> list:
    """The vehicles of a run's ``traffic`` mapping (a list of ``TwinVehicle``).

    Keys: ``vehicles_per_minute`` (both directions together), ``classes`` ({name: share}),
    ``speed_m_s`` ([low, high], uniform), ``directions`` (both, positive or negative),
    ``start_s``/``end_s`` (arrivals between them; default the whole run).
    """
    from bridge_modal.twin.run import TwinVehicle     # run.py imports this module
    spec = as_mapping(spec, "traffic")
    check_keys(spec, KEYS, (), "traffic")
    rate = number("traffic: vehicles_per_minute", spec.get("vehicles_per_minute", 2.0),
                   low=0.0, low_open=True, high=MAX_VEHICLES_PER_MINUTE)
    if rate * duration_s / 60.0 > MAX_RUN_VEHICLES:
        raise BridgeModalError(f"traffic: vehicles_per_minute × duration_s: about "
                               f"{rate * duration_s / 60.0:.3g} vehicles, more than "
                               f"{MAX_RUN_VEHICLES} in one run (split the run)")
    shares = as_mapping(spec.get("classes") or {}, "traffic: classes")
    if not shares:
        raise BridgeModalError("traffic: classes: expected {class: share, ...}, got {}")
    names = []
    for name, share in shares.items():
        if name not in classes:
            known = ", ".join(sorted(classes)) or "none: give vehicle_classes"
            raise BridgeModalError(f"traffic: classes: unknown {name!r} (known: {known})")
        number(f"traffic: classes: {name}", share, low=0.0, low_open=True)
        names.append(name)
    p = np.array([float(shares[n]) for n in names])
    p /= p.sum()
    speeds = spec.get("speed_m_s", [12.0, 25.0])
    if not isinstance(speeds, list) or len(speeds) != 2:
        raise BridgeModalError(f"traffic: speed_m_s: expected [low, high], got {speeds!r}")
    lo = number("traffic: speed_m_s[0]", speeds[0], low=0.0, low_open=True)
    hi = number("traffic: speed_m_s[1]", speeds[1], low=lo, high=MAX_SPEED_M_S)
    directions = spec.get("directions", "both")
    dirs = {"both": (1, -1), "positive": (1,), "negative": (-1,)}.get(directions)
    if dirs is None:
        raise BridgeModalError(f"traffic: directions: expected both, positive or negative, "
                               f"got {directions!r}")
    t0 = number("traffic: start_s", spec.get("start_s", 0.0), low=0.0)
    t1 = number("traffic: end_s", spec.get("end_s", duration_s), low=t0)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7AFF1C]))
    per_dir = rate / 60.0 / len(dirs)
    out = []
    n = 0
    for d in dirs:
        t = t0 + float(rng.exponential(1.0 / per_dir))
        while t < t1:
            cls = names[int(rng.choice(len(names), p=p))]
            speed = float(rng.uniform(lo, hi))
            params = dict(classes[cls]) if d > 0 else mirrored(classes[cls])
            a = float(params["wheelbase"])
            if d > 0:   # front (wheel 2) at −ENTRY_M when it arrives
                x0 = -ENTRY_M - a - speed * t
            else:       # front (wheel 1) at deck + ENTRY_M
                x0 = deck_m + ENTRY_M + speed * t
            n += 1
            vid = f"{cls.split('_')[-1]}-{n:04d}"
            out.append(TwinVehicle(Vehicle(id=vid, x=x0, **params), d * speed, (0.0, 0.0), cls))
            t += max(MIN_HEADWAY_S, float(rng.exponential(1.0 / per_dir)))
    return out
