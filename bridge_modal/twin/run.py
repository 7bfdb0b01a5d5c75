"""A twin run: the bridge, the traffic, the environment and the sensors of one simulation.

A run file (YAML or JSON; SI units) holds::

    bridge:   {spans, flexural_rigidity, mass_per_length}    # as in scenario files
    vehicle_classes: config/vehicle_classes.yaml              # optional: a path or a mapping
    vehicles:                                                 # optional list
      - {id: truck-1, x: -10.0, speed_m_s: 15.0, class: anchor_truck}
      - {id: car-1, x: 90.0, speed_m_s: -20.0, wheel_mass_1: 45.0, ...}   # the ten keys
    traffic: {vehicles_per_minute: 3, classes: {car: 0.7, anchor_truck: 0.3},
              speed_m_s: [12, 25], directions: both}          # optional random arrivals
    sensors: [{name: s1, x: 12.5}, ...]
    duration_s: 600
    sample_rate_hz: 200
    damping_ratio: 0.01            # of every bare bridge mode, or a list (last value repeats)
    roughness: none                # or an ISO 8608 class letter A…H
    ambient: default               # none, default, or {force_psd_n2_per_hz, band_hz, points, end_s}
    gravity: true
    initial_state: static          # static equilibrium at t = 0, or rest (undeformed, at rest)
    temperature: 15.0              # °C constant, or a schedule / series (see TemperatureModel)
    damage: [{span: 1, from_m: 10, to_m: 20, loss: 0.04, start_s: 100, end_s: 200}]
    noise: {acceleration_m_s2_per_sqrt_hz: 1.0e-5, deflection_m_per_sqrt_hz: 0.0}
    anti_alias: true
    seed: 1

A vehicle's ``x`` is wheel 1 (the smaller x) at t = 0; a negative ``speed_m_s`` drives towards
−x. Vehicle parameters are in the deck's frame (wheel 1 is the wheel with the smaller x), as in
scenario files (a ``class`` is written for driving towards +x and is mirrored for a negative
speed, as on the traffic topics); the optional ``suspension_damping_1``/``_2`` (N·s/m, default 0: the exact model
is undamped) add dashpots beside the suspension springs.

Every problem raises :class:`BridgeModalError` naming the field and the value, once, here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from bridge_modal.core.model import VEHICLE_PARAMETER_KEYS, Bridge, Vehicle
from bridge_modal.errors import BridgeModalError
from bridge_modal.traffic import mirrored
from bridge_modal.io.plausible import check_vehicle
from bridge_modal.twin.checks import (MAX_DURATION_S, MAX_SAMPLE_RATE_HZ, MAX_SAMPLES,
                                      MAX_SPEED_M_S, as_mapping, check_keys, number)
from bridge_modal.twin.environment import DamageZone, TemperatureModel

ISO_CLASSES = "ABCDEFGH"
TOP_KEYS = ("description", "bridge", "vehicle_classes", "vehicles", "traffic", "sensors",
            "duration_s", "sample_rate_hz", "damping_ratio", "roughness", "ambient", "gravity",
            "initial_state", "temperature", "damage", "noise", "anti_alias", "seed",
            "time_step_s", "accurate_up_to_hz", "element_length_m", "bridge_modes_up_to_hz",
            "approach_m")
VEHICLE_EXTRA_KEYS = ("suspension_damping_1", "suspension_damping_2")
NOISE_KEYS = ("acceleration_m_s2_per_sqrt_hz", "deflection_m_per_sqrt_hz")


@dataclass(frozen=True)
class TwinVehicle:
    """A half-car driving at constant speed.

    Attributes:
        vehicle: the half-car with ``x`` = wheel 1 at t = 0 (m), parameters in the deck frame.
        speed_m_s: velocity along x (m/s); negative drives towards −x, 0 is parked.
        suspension_damping_n_s_m: dashpots beside suspension springs 1 and 2 (N·s/m).
        vehicle_class: the class name it was built from ("" for explicit parameters).
    """

    vehicle: Vehicle
    speed_m_s: float
    suspension_damping_n_s_m: tuple[float, float] = (0.0, 0.0)
    vehicle_class: str = ""

    @property
    def id(self) -> str:
        """The vehicle's id."""
        return self.vehicle.id

    def wheel1_x_m(self, t_s: np.ndarray | float) -> np.ndarray | float:
        """x of wheel 1 (m) at time ``t_s`` (s)."""
        return self.vehicle.x + self.speed_m_s * t_s


@dataclass(frozen=True)
class Sensor:
    """A sensor on the deck: ``name`` and position ``x_m`` (m from the left abutment)."""

    name: str
    x_m: float


@dataclass(frozen=True)
class Ambient:
    """Band-limited random load along the deck (what wind, micro-tremor and pedestrians give).

    Attributes:
        force_psd_n2_per_hz: one-sided PSD of each point force (N²/Hz), flat in the band.
        band_hz: (low, high) edges of the band (Hz).
        points: number of independent point forces, evenly spread over the deck.
        end_s: the load stops at this time (s; inf: never), for free-decay runs.
    """

    force_psd_n2_per_hz: float
    band_hz: tuple[float, float]
    points: int
    end_s: float = math.inf


@dataclass(frozen=True)
class Noise:
    """White sensor noise: densities in (m/s²)/√Hz and m/√Hz (0: ideal sensors)."""

    acceleration_m_s2_per_sqrt_hz: float = 0.0
    deflection_m_per_sqrt_hz: float = 0.0


@dataclass(frozen=True)
class TwinRun:
    """Everything one simulation needs (validated). Units in the names; see the module doc."""

    bridge: Bridge
    vehicles: tuple[TwinVehicle, ...]
    sensors: tuple[Sensor, ...]
    duration_s: float
    sample_rate_hz: float
    damping_ratio: tuple[float, ...]
    roughness: str                      # "none" or an ISO 8608 class letter
    ambient: Ambient | None
    gravity: bool
    initial_state: str                  # "static" or "rest"
    temperature: TemperatureModel
    damage: tuple[DamageZone, ...]
    noise: Noise
    anti_alias: bool
    seed: int
    time_step_s: float | None = None
    accurate_up_to_hz: float | None = None
    element_length_m: float | None = None
    bridge_modes_up_to_hz: float | None = None
    approach_m: float = 30.0
    description: str = ""
    classes: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    @property
    def deck_length_m(self) -> float:
        """Deck length (m)."""
        return self.bridge.length_m


def _vehicle(where: str, data: Any, classes: Mapping[str, Mapping[str, float]]) -> TwinVehicle:
    data = as_mapping(data, where)
    allowed = ("id", "x", "speed_m_s", "class") + VEHICLE_PARAMETER_KEYS + VEHICLE_EXTRA_KEYS
    check_keys(data, allowed, ("id", "x", "speed_m_s"), where)
    vid = data["id"]
    if isinstance(vid, (int, float)) and not isinstance(vid, bool):
        vid = str(vid)
    cls = data.get("class", "")
    if cls:
        if not isinstance(cls, str) or cls not in classes:
            known = ", ".join(sorted(classes)) or "none: give vehicle_classes"
            raise BridgeModalError(f"{where}: class: unknown {cls!r} (known: {known})")
        params = dict(classes[cls])
        if _is_negative(data["speed_m_s"]):
            # Classes are written for driving towards +x (wheel 1 at the rear), as the traffic
            # topics define them; a vehicle driving towards −x has its front at wheel 1.
            params = mirrored(params)
        params.update({k: data[k] for k in VEHICLE_PARAMETER_KEYS if k in data})
    else:
        missing = [k for k in VEHICLE_PARAMETER_KEYS if k not in data]
        if missing:
            raise BridgeModalError(f"{where}: missing key {missing[0]!r} (or give a class)")
        params = {k: data[k] for k in VEHICLE_PARAMETER_KEYS}
    try:
        v = check_vehicle(Vehicle(id=vid, x=data["x"], **params))
    except BridgeModalError as exc:
        raise BridgeModalError(f"{where}: {exc}") from None
    speed = number(f"{where}: speed_m_s", data["speed_m_s"], low=-MAX_SPEED_M_S,
                   high=MAX_SPEED_M_S)
    d1, d2 = (number(f"{where}: {k}", data.get(k, 0.0), low=0.0) for k in VEHICLE_EXTRA_KEYS)
    return TwinVehicle(v, speed, (d1, d2), cls or "")


def _is_negative(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and value < 0


def _sensors(data: Any) -> tuple[Sensor, ...]:
    if not isinstance(data, list) or not data:
        raise BridgeModalError(f"sensors: expected a non-empty list of {{name, x}}, got {data!r}")
    out, seen = [], set()
    for i, s in enumerate(data):
        where = f"sensors[{i}]"
        s = as_mapping(s, where)
        check_keys(s, ("name", "x"), ("name", "x"), where)
        name = s.get("name")
        if not isinstance(name, str) or not name or not all(
                c.isalnum() or c == "_" for c in name) or name[0].isdigit():
            raise BridgeModalError(f"{where}: name: expected letters, digits and _ (a ROS topic "
                                   f"name part, not starting with a digit), got {name!r}")
        if name in seen:
            raise BridgeModalError(f"{where}: name: duplicate {name!r}")
        seen.add(name)
        out.append(Sensor(name, number(f"{where}: x", s["x"])))
    return tuple(out)


def _damping(value: Any) -> tuple[float, ...]:
    values = value if isinstance(value, list) else [value]
    if not values:
        raise BridgeModalError("damping_ratio: expected a number or a non-empty list, got []")
    return tuple(number(f"damping_ratio[{i}]" if isinstance(value, list) else "damping_ratio",
                         v, low=0.0, high=0.5) for i, v in enumerate(values))


def _ambient(value: Any, deck_m: float, sample_rate_hz: float, bridge: Bridge) -> Ambient | None:
    if value is None or value == "none":
        return None
    # The default: a flat load spectrum from 0.5 Hz to 0.4·fs at one point every ~5 m, of a
    # strength that gives the milli-g deck accelerations typical of ambient bridge records.
    points = max(4, int(round(deck_m / 5.0)))
    mass = sum(m * s for m, s in zip(bridge.mass_per_length, bridge.spans))
    default = dict(force_psd_n2_per_hz=(4.0e-5 * mass) ** 2 / points, band_hz=[0.5, 0.4 *
                   sample_rate_hz], points=points, end_s=math.inf)
    if value == "default":
        data: Mapping = default
    else:
        if isinstance(value, str):
            raise BridgeModalError(f"ambient: expected none, default or a mapping, got {value!r}")
        data = {**default, **as_mapping(value, "ambient")}
        check_keys(data, tuple(default), (), "ambient")
    band = data["band_hz"]
    if not isinstance(band, (list, tuple)) or len(band) != 2:
        raise BridgeModalError(f"ambient: band_hz: expected [low, high] in Hz, got {band!r}")
    lo = number("ambient: band_hz[0]", band[0], low=0.0, low_open=True)
    hi = number("ambient: band_hz[1]", band[1], low=lo, low_open=True)
    if hi >= 0.5 * sample_rate_hz * 4:
        raise BridgeModalError(f"ambient: band_hz[1]: must lie below twice the sample rate, "
                               f"got {band[1]!r}")
    pts = data["points"]
    if isinstance(pts, bool) or not isinstance(pts, int) or pts < 1:
        raise BridgeModalError(f"ambient: points: expected a positive integer, got {pts!r}")
    end = data["end_s"]
    if end is None or end == "never" or (isinstance(end, float) and end == math.inf):
        end = math.inf
    else:
        end = number("ambient: end_s", end, low=0.0)
    return Ambient(number("ambient: force_psd_n2_per_hz", data["force_psd_n2_per_hz"], low=0.0),
                   (lo, hi), pts, end)


def _classes(value: Any, base: Path | None) -> dict[str, dict[str, float]]:
    from bridge_modal.io.scenario import load_vehicle_classes, vehicle_classes_from_mapping
    if value is None:
        return {}
    if isinstance(value, str):
        p = Path(value)
        if not p.is_absolute() and base is not None and not p.exists():
            p = base / p
        try:
            return load_vehicle_classes(p)
        except BridgeModalError as exc:
            raise BridgeModalError(f"vehicle_classes: {exc}") from None
    return vehicle_classes_from_mapping(value, "vehicle_classes")


def run_from_mapping(data: Any, base_dir: str | Path | None = None) -> TwinRun:
    """A validated :class:`TwinRun` from the parsed content of a run file; relative paths
    (``vehicle_classes``) are looked up beside ``base_dir`` when not found as given."""
    from bridge_modal.io.scenario import bridge_from_mapping
    data = as_mapping(data, "run")
    check_keys(data, TOP_KEYS, ("bridge", "sensors", "duration_s", "sample_rate_hz"), "run")
    bridge = bridge_from_mapping(data["bridge"])
    deck = bridge.length_m
    base = Path(base_dir) if base_dir is not None else None
    classes = _classes(data.get("vehicle_classes"), base)
    duration = number("duration_s", data["duration_s"], low=0.0, low_open=True,
                      high=MAX_DURATION_S)
    fs = number("sample_rate_hz", data["sample_rate_hz"], low=0.0, low_open=True,
                high=MAX_SAMPLE_RATE_HZ)
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise BridgeModalError(f"seed: expected a non-negative integer, got {seed!r}")
    vehicles = _all_vehicles(data, classes, deck, duration, seed)
    sensors = _sensors(data["sensors"])
    samples = duration * fs * len(sensors)
    if samples > MAX_SAMPLES:
        raise BridgeModalError(f"duration_s × sample_rate_hz × sensors: {samples:.3g} samples, "
                               f"more than {MAX_SAMPLES:.0e} (split the run)")
    for i, s in enumerate(sensors):
        if not 0.0 < s.x_m < deck:
            raise BridgeModalError(f"sensors[{i}]: x: must lie on the deck, 0 < x < {deck:g} m, "
                                   f"got {s.x_m!r}")
    rough = _roughness(data.get("roughness", "none"))
    gravity, anti_alias, initial = _switches(data)
    noise_d = as_mapping(data.get("noise") or {}, "noise")
    check_keys(noise_d, NOISE_KEYS, (), "noise")
    noise = Noise(*(number(f"noise: {k}", noise_d.get(k, 0.0), low=0.0) for k in NOISE_KEYS))
    damage_raw = data.get("damage") or []
    if not isinstance(damage_raw, list):
        raise BridgeModalError(f"damage: expected a list, got {damage_raw!r}")
    damage = tuple(DamageZone.from_mapping(f"damage[{i}]", d, bridge)
                   for i, d in enumerate(damage_raw))

    def optional(key: str, **kw) -> float | None:
        return None if data.get(key) is None else number(key, data[key], **kw)

    dt = optional("time_step_s", low=0.0, low_open=True)
    if dt is not None:
        ratio = 1.0 / (fs * dt)
        if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
            raise BridgeModalError(f"time_step_s: must divide the sample interval 1/{fs:g} s "
                                   f"a whole number of times, got {data['time_step_s']!r}")
    desc = data.get("description", "")
    approach = optional("approach_m", low=0.0)
    return TwinRun(
        bridge=bridge, vehicles=tuple(vehicles), sensors=sensors, duration_s=duration,
        sample_rate_hz=fs, damping_ratio=_damping(data.get("damping_ratio", 0.01)),
        roughness=rough,
        ambient=_ambient(data.get("ambient", "none"), deck, fs, bridge), gravity=gravity,
        initial_state=initial,
        temperature=TemperatureModel.from_value(data.get("temperature")), damage=damage,
        noise=noise, anti_alias=anti_alias, seed=seed, time_step_s=dt,
        accurate_up_to_hz=optional("accurate_up_to_hz", low=0.0, low_open=True),
        element_length_m=optional("element_length_m", low=0.0, low_open=True),
        bridge_modes_up_to_hz=optional("bridge_modes_up_to_hz", low=0.0, low_open=True),
        approach_m=30.0 if approach is None else approach,
        description=str(desc), classes=classes)


def _all_vehicles(data: Mapping, classes: Mapping, deck_m: float, duration_s: float,
                  seed: int) -> list[TwinVehicle]:
    """The run's listed vehicles and its random traffic (ids distinct)."""
    from bridge_modal.twin.traffic import random_traffic
    raw = data.get("vehicles") or []
    if not isinstance(raw, list):
        raise BridgeModalError(f"vehicles: expected a list, got {raw!r}")
    vehicles = [_vehicle(f"vehicles[{i}]", v, classes) for i, v in enumerate(raw)]
    if data.get("traffic") is not None:
        vehicles += random_traffic(data["traffic"], classes, deck_m, duration_s, seed)
    ids = set()
    for tv in vehicles:
        if tv.id in ids:
            raise BridgeModalError(f"vehicles: duplicate id {tv.id!r}")
        ids.add(tv.id)
    return vehicles


def _roughness(value: Any) -> str:
    """The road's ISO 8608 class, A…H, or "none"."""
    rough = "none" if value is None else value
    if not (rough == "none" or (isinstance(rough, str) and len(rough) == 1
                                and rough.upper() in ISO_CLASSES)):
        raise BridgeModalError(f"roughness: expected none or an ISO 8608 class A…H, got {rough!r}")
    return rough if rough == "none" else rough.upper()


def _switches(data: Mapping) -> tuple[bool, bool, str]:
    """gravity, anti_alias (true or false) and initial_state (static or rest)."""
    gravity = data.get("gravity", True)
    anti_alias = data.get("anti_alias", True)
    for k, v in (("gravity", gravity), ("anti_alias", anti_alias)):
        if not isinstance(v, bool):
            raise BridgeModalError(f"{k}: expected true or false, got {v!r}")
    initial = data.get("initial_state", "static")
    if initial not in ("static", "rest"):
        raise BridgeModalError(f"initial_state: expected static or rest, got {initial!r}")
    return gravity, anti_alias, initial


def load_run(path_or_dict: str | Path | Mapping) -> TwinRun:
    """A validated run from a run file (``.yaml``/``.yml``/``.json``) or an already parsed
    mapping. Raises :class:`BridgeModalError` naming the file, the field and the value."""
    from bridge_modal.io.scenario import read_structured
    if isinstance(path_or_dict, Mapping):
        return run_from_mapping(path_or_dict)
    path = Path(path_or_dict)
    data = read_structured(path)
    try:
        return run_from_mapping(data, base_dir=path.parent)
    except BridgeModalError as exc:
        raise BridgeModalError(f"{path}: {exc}") from None
