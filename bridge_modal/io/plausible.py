"""The range of physical values the tool is built and tested for, checked where input enters
(scenario and vehicle-class files, node parameters, vehicle announcements, twin run files).

The core solver is general — its tests use dimensionless beams and vanishing masses — but a
file or a message with an EI of 1e300 N·m², a mass of 1e-300 kg or a wheelbase of a nanometre
is a mistake, and it would meet the solver as an ill-conditioned problem: a LinAlgError, a
search that does not end in useful time, or no roots found. It is refused here with one line
naming the field, the value and the range instead.

Vehicles have two tiers. :data:`VEHICLE_LIMITS` is what the solver is proved to handle: a value
just inside each limit, the others those of a car, solves with the exact solver and the
independent FE agreeing to 3·10⁻⁵ or better below 30 Hz, with a completeness proof
(``test/test_input_errors.py``); outside them a value is refused. :data:`VEHICLE_RANGES` is what
road vehicles have (with a wide margin); a value between the two — a very soft, light trailer,
a wheelbase of 70 m for a long special transport — gets one warning naming the value and the
range, and is solved.
"""

from __future__ import annotations

import warnings

from bridge_modal.core.model import Bridge, Vehicle
from bridge_modal.errors import BridgeModalError

#: (low, high) per quantity, SI units.
BRIDGE_RANGES = {"spans": (0.5, 5000.0), "flexural_rigidity": (1e4, 1e16),
                 "mass_per_length": (1.0, 1e7)}
#: What the solver handles (refused outside), SI units.
VEHICLE_LIMITS = {"wheel_mass_1": (1e-4, 1e7), "wheel_mass_2": (1e-4, 1e7),
                  "body_mass": (1e-3, 1e8), "body_pitch_inertia": (1e-6, 1e12),
                  "suspension_stiffness_1": (1e-2, 1e13), "suspension_stiffness_2": (1e-2, 1e13),
                  "tyre_stiffness_1": (1e-1, 1e13), "tyre_stiffness_2": (1e-1, 1e13),
                  "wheelbase": (1e-3, 1e4)}
#: What road vehicles have (a warning outside), SI units.
VEHICLE_RANGES = {"wheel_mass_1": (0.1, 1e5), "wheel_mass_2": (0.1, 1e5),
                  "body_mass": (1.0, 1e6), "body_pitch_inertia": (1e-2, 1e9),
                  "suspension_stiffness_1": (10.0, 1e11), "suspension_stiffness_2": (10.0, 1e11),
                  "tyre_stiffness_1": (100.0, 1e11), "tyre_stiffness_2": (100.0, 1e11),
                  "wheelbase": (0.05, 50.0)}


def _check(where: str, value: float, lo: float, hi: float) -> None:
    if not lo <= value <= hi:
        raise BridgeModalError(f"{where}: {value:g} is outside the range this tool handles "
                               f"({lo:g} … {hi:g})")


def check_bridge(bridge: Bridge, where: str = "bridge") -> Bridge:
    """``bridge`` if every span, EI and m is in range, else BridgeModalError naming it."""
    for key, (lo, hi) in BRIDGE_RANGES.items():
        for i, v in enumerate(getattr(bridge, key)):
            _check(f"{where}.{key}[{i}]", v, lo, hi)
    return bridge


class UnusualValue(UserWarning):
    """A value the solver handles but road vehicles do not have (see the module doc)."""


def unusual(vehicle: Vehicle) -> list[str]:
    """One line per parameter of ``vehicle`` outside :data:`VEHICLE_RANGES` (inside the
    limits): what a warning says."""
    out = []
    for key, (lo, hi) in VEHICLE_RANGES.items():
        v = getattr(vehicle, key)
        if not lo <= v <= hi:
            out.append(f"vehicle {vehicle.id!r}: {key}: {v:g} is beyond road vehicles "
                       f"({lo:g} … {hi:g}); solved as given")
    return out


def check_vehicle(vehicle: Vehicle, notes: list[str] | None = None) -> Vehicle:
    """``vehicle`` if every parameter is within :data:`VEHICLE_LIMITS`, else BridgeModalError
    naming it. A value beyond road vehicles (inside the limits) is appended to ``notes`` when
    given, else warned about (:class:`UnusualValue`)."""
    for key, (lo, hi) in VEHICLE_LIMITS.items():
        _check(f"vehicle {vehicle.id!r}: {key}", getattr(vehicle, key), lo, hi)
    for text in unusual(vehicle):
        if notes is not None:
            notes.append(text)
        else:
            warnings.warn(text, UnusualValue, stacklevel=2)
    return vehicle
