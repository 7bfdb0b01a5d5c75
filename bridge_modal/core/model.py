"""The physical model: a continuous Euler–Bernoulli bridge and the half-car vehicles on it.

Paper, Sect. 2 and Fig. 1. The bridge is a chain of spans, pinned (zero deflection, zero moment)
at both abutments and at every intermediate support, each span with its own flexural rigidity EI
and mass per unit length m (the paper's beam is uniform; per-span values are our extension).

A vehicle is the paper's half-car with four degrees of freedom (Eqs. 4–5): wheel (unsprung)
masses ``m_t1``, ``m_t2`` on tyre springs ``k_a1``, ``k_a2`` that touch the deck, and a body of
mass ``m_b`` and pitch inertia ``I_b`` on suspension springs ``k_t1``, ``k_t2``. Wheel 1 is the
wheel with the smaller x; wheel 2 stands ``a`` further on. The body's centre of gravity lies
``s1·a`` from wheel 1 and ``s2·a = (1 − s1)·a`` from wheel 2.

Everything is SI: metres, kilograms, newtons, seconds. Values are checked once, when the objects
are built; an invalid value raises :class:`~bridge_modal.errors.BridgeModalError` naming the
field and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from operator import attrgetter
from typing import Iterable, Sequence

from bridge_modal.errors import BridgeModalError

#: Vehicle parameter keys as used in scenario files and ROS messages, with their units.
VEHICLE_PARAMETER_UNITS: dict[str, str] = {
    "wheel_mass_1": "kg",
    "wheel_mass_2": "kg",
    "body_mass": "kg",
    "body_pitch_inertia": "kg·m²",
    "suspension_stiffness_1": "N/m",
    "suspension_stiffness_2": "N/m",
    "tyre_stiffness_1": "N/m",
    "tyre_stiffness_2": "N/m",
    "wheelbase": "m",
    "cg_fraction": "1 (0 < s1 < 1)",
}
VEHICLE_PARAMETER_KEYS: tuple[str, ...] = tuple(VEHICLE_PARAMETER_UNITS)
_PARAMETERS_OF = attrgetter(*VEHICLE_PARAMETER_KEYS)     # one C call for the ten values


def _finite(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise naming ``name`` when it is not a finite number."""
    if isinstance(value, bool):
        raise BridgeModalError(f"{name}: expected a number, got {value!r}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise BridgeModalError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(number):
        raise BridgeModalError(f"{name}: must be finite, got {value!r}")
    return number


def _positive(name: str, value: object) -> float:
    number = _finite(name, value)
    if number <= 0.0:
        raise BridgeModalError(f"{name}: must be > 0, got {value!r}")
    return number


def _per_span(name: str, value: object, n_spans: int) -> tuple[float, ...]:
    """One positive value for every span: a scalar is repeated, a list must have one per span."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return tuple(_positive(name, value) for _ in range(n_spans))
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise BridgeModalError(f"{name}: expected a number or a list of numbers, got {value!r}")
    values = list(value)
    if len(values) == 1:
        values = values * n_spans
    if len(values) != n_spans:
        raise BridgeModalError(
            f"{name}: expected 1 or {n_spans} values (one per span), got {len(values)}")
    return tuple(_positive(f"{name}[{i}]", v) for i, v in enumerate(values))


@dataclass(frozen=True)
class Bridge:
    """A continuous beam, pinned at both abutments and at every intermediate support.

    Attributes:
        spans: span lengths in m, left to right.
        flexural_rigidity: EI of each span in N·m² (a scalar input is repeated).
        mass_per_length: m of each span in kg/m (a scalar input is repeated).
    """

    spans: tuple[float, ...]
    flexural_rigidity: tuple[float, ...]
    mass_per_length: tuple[float, ...]

    def __post_init__(self) -> None:
        spans = self.spans
        if isinstance(spans, (int, float)) and not isinstance(spans, bool):
            spans = (spans,)
        if isinstance(spans, (str, bytes)) or not isinstance(spans, Iterable):
            raise BridgeModalError(f"bridge.spans: expected a list of lengths in m, got {spans!r}")
        spans_t = tuple(_positive(f"bridge.spans[{i}]", s) for i, s in enumerate(spans))
        if not spans_t:
            raise BridgeModalError("bridge.spans: at least one span is needed, got []")
        object.__setattr__(self, "spans", spans_t)
        object.__setattr__(self, "flexural_rigidity", _per_span(
            "bridge.flexural_rigidity", self.flexural_rigidity, len(spans_t)))
        object.__setattr__(self, "mass_per_length", _per_span(
            "bridge.mass_per_length", self.mass_per_length, len(spans_t)))

    @property
    def length_m(self) -> float:
        """Total deck length in m."""
        return math.fsum(self.spans)

    @property
    def support_positions_m(self) -> tuple[float, ...]:
        """x of every support in m, abutments included (len = spans + 1)."""
        out = [0.0]
        for s in self.spans:
            out.append(out[-1] + s)
        out[-1] = self.length_m
        return tuple(out)


@dataclass(frozen=True)
class Vehicle:
    """A half-car (paper Eqs. 4–5). All values SI; ``x`` is wheel 1's position in m from the
    left abutment (it may lie off the deck: a wheel off the deck rests on rigid ground).

    Attributes:
        id: identifier, unique within a scenario.
        x: position of wheel 1 in m.
        wheel_mass_1, wheel_mass_2: unsprung masses m_t1, m_t2 in kg.
        body_mass: sprung mass m_b in kg.
        body_pitch_inertia: I_b in kg·m².
        suspension_stiffness_1, suspension_stiffness_2: k_t1, k_t2 in N/m.
        tyre_stiffness_1, tyre_stiffness_2: k_a1, k_a2 in N/m.
        wheelbase: a in m.
        cg_fraction: s1, the body CG's distance from wheel 1 as a fraction of a.
    """

    id: str
    x: float
    wheel_mass_1: float
    wheel_mass_2: float
    body_mass: float
    body_pitch_inertia: float
    suspension_stiffness_1: float
    suspension_stiffness_2: float
    tyre_stiffness_1: float
    tyre_stiffness_2: float
    wheelbase: float
    cg_fraction: float

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id:
            raise BridgeModalError(f"vehicle id: expected a non-empty string, got {self.id!r}")
        where = f"vehicle {self.id!r}"
        object.__setattr__(self, "x", _finite(f"{where}: x", self.x))
        for key in VEHICLE_PARAMETER_KEYS:
            value = _positive(f"{where}: {key}", getattr(self, key))
            object.__setattr__(self, key, value)
        if not 0.0 < self.cg_fraction < 1.0:
            raise BridgeModalError(
                f"{where}: cg_fraction: must lie in (0, 1), got {self.cg_fraction!r}")

    @property
    def x2(self) -> float:
        """Position of wheel 2 in m (x + wheelbase)."""
        return self.x + self.wheelbase

    def parameters(self) -> dict[str, float]:
        """The ten vehicle parameters (not id or x) as a dict keyed like scenario files."""
        return {key: getattr(self, key) for key in VEHICLE_PARAMETER_KEYS}

    @cached_property
    def parameter_key(self) -> tuple[float, ...]:
        """The ten parameters as a tuple (hashable; identifies a vehicle class)."""
        return _PARAMETERS_OF(self)

    def moved_to(self, x: float) -> "Vehicle":
        """The same vehicle with wheel 1 at ``x`` (m). Only ``x`` is checked (the parameters
        were, when this vehicle was made), and the copy shares the parameter key: traffic
        moves the same vehicles layout after layout."""
        self.parameter_key              # cached here first, so that every copy shares it
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        object.__setattr__(new, "x", _finite(f"vehicle {self.id!r}: x", x))
        return new


@dataclass(frozen=True)
class Scenario:
    """A bridge and the vehicles on or near it at one instant."""

    bridge: Bridge
    vehicles: tuple[Vehicle, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        vehicles = tuple(self.vehicles)
        seen: set[str] = set()
        for v in vehicles:
            if not isinstance(v, Vehicle):
                raise BridgeModalError(f"vehicles: expected Vehicle objects, got {v!r}")
            if v.id in seen:
                raise BridgeModalError(f"vehicles: duplicate id {v.id!r}")
            seen.add(v.id)
        object.__setattr__(self, "vehicles", vehicles)

    def with_vehicles(self, vehicles: Sequence[Vehicle]) -> "Scenario":
        """The same bridge with another set of vehicles."""
        return Scenario(self.bridge, tuple(vehicles))
