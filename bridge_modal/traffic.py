"""Synthetic traffic: vehicles driving over the deck at constant speed, in either direction,
turned into the layouts and parameter sets a traffic-sensing system would publish.

Used by the bag generator (``bags/make_bags.py``) and the benchmarks. Conventions are the
node's: a layout is the x of every vehicle's wheel 1 (the wheel with the smaller x, m from the
left abutment). A vehicle driving towards −x has its front axle at the smaller x, so its
parameter set is the class's mirrored: wheel 1 ↔ wheel 2 and ``cg_fraction`` → 1 − s1.
Everything is a function of the time passed in (s); no clocks, no randomness here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

from bridge_modal.errors import BridgeModalError


@dataclass(frozen=True)
class Trip:
    """One vehicle's crossing.

    Attributes:
        id: vehicle id.
        vehicle_class: name of its parameter set.
        start_s: time its front reaches the start of the observed zone (s).
        speed_m_s: speed (m/s, > 0).
        direction: +1 drives towards +x (enters at the left abutment), −1 towards −x.
    """

    id: str
    vehicle_class: str
    start_s: float
    speed_m_s: float
    direction: int = 1

    def __post_init__(self):
        if not self.speed_m_s > 0:
            raise BridgeModalError(f"trip {self.id!r}: speed_m_s: must be > 0, "
                                   f"got {self.speed_m_s!r}")
        if self.direction not in (1, -1):
            raise BridgeModalError(f"trip {self.id!r}: direction: must be +1 or -1, "
                                   f"got {self.direction!r}")


def mirrored(params: Mapping[str, float]) -> dict[str, float]:
    """The parameter set of the same vehicle facing the other way (wheel 1 ↔ wheel 2)."""
    out = dict(params)
    for a, b in (("wheel_mass_1", "wheel_mass_2"),
                 ("suspension_stiffness_1", "suspension_stiffness_2"),
                 ("tyre_stiffness_1", "tyre_stiffness_2")):
        out[a], out[b] = params[b], params[a]
    out["cg_fraction"] = 1.0 - params["cg_fraction"]
    return out


def trip_parameters(trip: Trip, classes: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
    """The parameter set of the vehicle of ``trip`` as it drives (mirrored when towards −x)."""
    try:
        params = dict(classes[trip.vehicle_class])
    except KeyError:
        raise BridgeModalError(f"trip {trip.id!r}: vehicle_class: unknown "
                               f"{trip.vehicle_class!r}") from None
    return params if trip.direction > 0 else mirrored(params)


def wheel1_x(trip: Trip, wheelbase_m: float, deck_length_m: float, margin_m: float,
             t_s: float) -> float:
    """x of wheel 1 (m) at time ``t_s``; the observed zone is [−margin, deck + margin]."""
    travelled = trip.speed_m_s * (t_s - trip.start_s)
    if trip.direction > 0:
        return -margin_m + travelled - wheelbase_m      # front (wheel 2) at −margin + travelled
    return deck_length_m + margin_m - travelled          # front (wheel 1) coming from the right


def layout(trips: Sequence[Trip], classes: Mapping[str, Mapping[str, float]],
           deck_length_m: float, t_s: float, margin_m: float = 5.0
           ) -> list[tuple[Trip, float]]:
    """The vehicles inside the observed zone at ``t_s`` with their wheel-1 x (m), in trip
    order: what a traffic system watching the deck and ``margin_m`` either side reports."""
    out = []
    for trip in trips:
        a = float(classes[trip.vehicle_class]["wheelbase"])
        x = wheel1_x(trip, a, deck_length_m, margin_m, t_s)
        if -margin_m <= x + a and x <= deck_length_m + margin_m and t_s >= trip.start_s:
            out.append((trip, x))
    return out

