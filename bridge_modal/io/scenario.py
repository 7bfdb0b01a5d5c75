"""Scenario files: a bridge and the vehicles on it, as YAML (``.yaml``/``.yml``) or JSON.

Format (SI units)::

    description: optional free text
    bridge:
      spans: [25.0, 30.0, 25.0]          # m, left to right
      flexural_rigidity: 1.0e11          # N·m², one value or one per span
      mass_per_length: 1.0e4             # kg/m, one value or one per span
    vehicles:                            # optional list
      - id: truck-1
        x: 12.5                          # m, wheel 1 (smaller x) from the left abutment
        wheel_mass_1: 1000.0             # kg
        ...                              # every key of model.VEHICLE_PARAMETER_UNITS

Every problem raises :class:`BridgeModalError` naming the file, the field and the value.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Mapping

import yaml

from bridge_modal.core.model import VEHICLE_PARAMETER_KEYS, Bridge, Scenario, Vehicle
from bridge_modal.errors import BridgeModalError
from bridge_modal.io.plausible import check_bridge, check_vehicle

class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1.0e11`` as a float, as YAML 1.2 and every engineer do
    (PyYAML's YAML 1.1 resolver wants ``1.0e+11`` and would return a string)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                |[-+]?\.(?:inf|Inf|INF)
                |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def load_yaml_text(text: str):
    """Parse YAML text with the scenario loader (safe, YAML 1.2 floats)."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader derives from SafeLoader


BRIDGE_KEYS = ("spans", "flexural_rigidity", "mass_per_length")
TOP_KEYS = ("description", "bridge", "vehicles")


def as_mapping(value: Any, where: str) -> Mapping:
    """``value`` if it is a mapping, else BridgeModalError naming ``where``."""
    if not isinstance(value, Mapping):
        raise BridgeModalError(f"{where}: expected a mapping, got {type(value).__name__}")
    return value


def check_keys(data: Mapping, allowed: tuple[str, ...], required: tuple[str, ...],
               where: str) -> None:
    """BridgeModalError naming ``where`` for the first key not ``allowed``, or the first
    ``required`` key missing."""
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise BridgeModalError(f"{where}: unknown key {unknown[0]!r} (allowed: "
                               f"{', '.join(allowed)})")
    for key in required:
        if key not in data:
            raise BridgeModalError(f"{where}: missing key {key!r}")


def bridge_from_mapping(data: Any, where: str = "bridge") -> Bridge:
    """A :class:`Bridge` from a mapping with the keys ``spans``, ``flexural_rigidity`` and
    ``mass_per_length``."""
    data = as_mapping(data, where)
    check_keys(data, BRIDGE_KEYS, BRIDGE_KEYS, where)
    return check_bridge(Bridge(spans=data["spans"], flexural_rigidity=data["flexural_rigidity"],
                               mass_per_length=data["mass_per_length"]), where)


def vehicle_from_mapping(data: Any, where: str = "vehicle") -> Vehicle:
    """A :class:`Vehicle` from a mapping with ``id``, ``x`` and the ten parameter keys."""
    data = as_mapping(data, where)
    keys = ("id", "x") + VEHICLE_PARAMETER_KEYS
    check_keys(data, keys, keys, where)
    vid = data["id"]
    if isinstance(vid, (int, float)) and not isinstance(vid, bool):
        vid = str(vid)
    return check_vehicle(Vehicle(id=vid, x=data["x"],
                                 **{k: data[k] for k in VEHICLE_PARAMETER_KEYS}))


def scenario_from_mapping(data: Any, where: str = "scenario") -> Scenario:
    """A :class:`Scenario` from the parsed content of a scenario file."""
    data = as_mapping(data, where)
    check_keys(data, TOP_KEYS, ("bridge",), where)
    bridge = bridge_from_mapping(data["bridge"], "bridge")
    raw = data.get("vehicles") or []
    if not isinstance(raw, list):
        raise BridgeModalError(f"vehicles: expected a list, got {type(raw).__name__}")
    vehicles = [vehicle_from_mapping(v, f"vehicles[{i}]") for i, v in enumerate(raw)]
    return Scenario(bridge, tuple(vehicles))


def scenario_to_mapping(scenario: Scenario) -> dict:
    """The inverse of :func:`scenario_from_mapping` (plain dicts, lists and floats)."""
    b = scenario.bridge
    return {
        "bridge": {"spans": list(b.spans), "flexural_rigidity": list(b.flexural_rigidity),
                   "mass_per_length": list(b.mass_per_length)},
        "vehicles": [{"id": v.id, "x": v.x, **v.parameters()} for v in scenario.vehicles],
    }


def read_structured(path: str | Path) -> Any:
    """Parse a YAML or JSON file chosen by its extension."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".yaml", ".yml", ".json"):
        raise BridgeModalError(f"{p}: unknown file type {suffix!r} (use .yaml, .yml or .json)")
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BridgeModalError(f"{p}: no such file") from None
    except UnicodeDecodeError as exc:
        raise BridgeModalError(f"{p}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at "
                               f"offset {exc.start})") from None
    except OSError as exc:
        raise BridgeModalError(f"{p}: cannot read ({exc.strerror})") from None
    try:
        return json.loads(text) if suffix == ".json" else load_yaml_text(text)
    except RecursionError:
        raise BridgeModalError(f"{p}: nested too deeply to read") from None
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BridgeModalError(f"{p}: not valid {suffix[1:].upper()}: {first}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (YAML or JSON by extension)."""
    data = read_structured(path)
    try:
        return scenario_from_mapping(data)
    except BridgeModalError as exc:
        raise BridgeModalError(f"{path}: {exc}") from None


def vehicle_classes_from_mapping(data: Any, where: str = "vehicle classes") -> dict[str, dict]:
    """Named parameter sets ``{class: {key: value}}``, each checked by building a vehicle."""
    data = as_mapping(data, where)
    out: dict[str, dict] = {}
    for name, params in data.items():
        here = f"{where}: class {name!r}"
        params = as_mapping(params, here)
        check_keys(params, VEHICLE_PARAMETER_KEYS, VEHICLE_PARAMETER_KEYS, here)
        v = check_vehicle(Vehicle(id=str(name), x=0.0,
                                  **{k: params[k] for k in VEHICLE_PARAMETER_KEYS}))
        out[str(name)] = v.parameters()
    return out


def load_vehicle_classes(path: str | Path) -> dict[str, dict]:
    """Read a vehicle classes file (YAML or JSON): ``{class: {parameter: value}}``."""
    try:
        return vehicle_classes_from_mapping(read_structured(path))
    except BridgeModalError as exc:
        if str(path) in str(exc):
            raise
        raise BridgeModalError(f"{path}: {exc}") from None
