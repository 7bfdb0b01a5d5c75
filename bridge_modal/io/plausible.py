"""The range of physical values the tool is built and tested for, checked where input enters
(scenario and vehicle-class files, node parameters, vehicle announcements, twin run files).

The core solver is general — its tests use dimensionless beams and vanishing masses — but a
file or a message with an EI of 1e300 N·m², a mass of 1e-300 kg or a wheelbase of a nanometre
is a mistake, and it would meet the solver as an ill-conditioned problem: a LinAlgError, a
search that does not end in useful time, or no roots found. It is refused here with one line
naming the field, the value and the range instead. The ranges hold every real road bridge
and road vehicle with a wide margin.
"""

from __future__ import annotations

from bridge_modal.core.model import Bridge, Vehicle
from bridge_modal.errors import BridgeModalError

#: (low, high) per quantity, SI units.
BRIDGE_RANGES = {"spans": (0.5, 5000.0), "flexural_rigidity": (1e4, 1e16),
                 "mass_per_length": (1.0, 1e7)}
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


def check_vehicle(vehicle: Vehicle) -> Vehicle:
    """``vehicle`` if every parameter is in range, else BridgeModalError naming it."""
    for key, (lo, hi) in VEHICLE_RANGES.items():
        _check(f"vehicle {vehicle.id!r}: {key}", getattr(vehicle, key), lo, hi)
    return vehicle
