"""The monitor's parameters: defaults, ranges, and their validation (node parameters
or a node config file), with what is built from them."""

from __future__ import annotations

import copy
import math
import numbers
from dataclasses import replace
from functools import partial
from typing import Any, Iterable, Mapping, Sequence


from bridge_modal.core.model import Bridge
from bridge_modal.errors import BridgeModalError
from bridge_modal.interface import MONITOR_PARAMETERS
from bridge_modal.io.paths import resolve_file
from bridge_modal.io.plausible import check_bridge
from bridge_modal.io.scenario import load_vehicle_classes
from bridge_modal.monitoring.health import HealthSettings


#: Defaults of the monitor's parameters (the bridge has none: it must be given), from the
#: interface table.
DEFAULTS: dict[str, Any] = {p.name: p.default for p in MONITOR_PARAMETERS}

#: Allowed range of each numeric parameter: (low, high, low excluded). One table for the
#: validation here and the node's parameter descriptors (``ros param describe`` shows it and
#: rclpy refuses a value outside it before the node sees it).
RANGES: dict[str, tuple[float, float, bool]] = {
    p.name: (p.low, p.high, p.low_open) for p in MONITOR_PARAMETERS
    if p.low is not None and p.high is not None}


def bridge_fingerprint(bridge: Bridge) -> dict:
    """What identifies a bridge in a baseline file: spans (m), EI (N·m²), m (kg/m) per span."""
    return {"spans": [float(v) for v in bridge.spans],
            "flexural_rigidity": [float(v) for v in bridge.flexural_rigidity],
            "mass_per_length": [float(v) for v in bridge.mass_per_length]}


def _number(values: Mapping[str, object], name: str) -> float:
    """Parameter ``name``, a number within its RANGES entry, or BridgeModalError."""
    v = values[name]
    lo, hi, strict = RANGES[name]
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) \
            or (v <= lo if strict else v < lo) or v > hi:
        raise BridgeModalError(f"{name}: must be in {'(' if strict else '['}{lo:g}, "
                               f"{hi:g}], got {v!r}")
    return float(v)


def _whole(values: Mapping[str, object], name: str) -> int:
    """Parameter ``name``, an integer, or BridgeModalError."""
    v = values[name]
    if not isinstance(v, int) or isinstance(v, bool):
        raise BridgeModalError(f"{name}: expected int, got {v!r}")
    return v


def _text(values: Mapping[str, object], name: str) -> str:
    """Parameter ``name``, a string, or BridgeModalError."""
    v = values[name]
    if not isinstance(v, str):
        raise BridgeModalError(f"{name}: expected str, got {v!r}")
    return v


def _floats(values: Mapping[str, object], name: str) -> tuple[float, ...]:
    """Parameter ``name``, one number or a list of them, or BridgeModalError."""
    v = values.get(name)
    if v is None:
        raise BridgeModalError(f"{name}: parameter not set")
    if isinstance(v, numbers.Real) and not isinstance(v, bool):
        return (float(v),)
    items = list(v) if isinstance(v, Iterable) and not isinstance(v, (str, bytes)) else None
    if items is None or not all(isinstance(x, numbers.Real) and not isinstance(x, bool)
                                for x in items):
        raise BridgeModalError(f"{name}: expected numbers, got {v!r}")
    return tuple(float(x) for x in items)


class FrozenAfterInit:
    """Settings whose attributes are set in ``__init__`` only: it ends with
    :meth:`_freeze`, and any later assignment raises AttributeError (new values make new
    settings)."""

    def _freeze(self) -> None:
        object.__setattr__(self, "_frozen", True)

    def __setattr__(self, name: str, value: object) -> None:
        if self.__dict__.get("_frozen"):
            raise AttributeError(f"{type(self).__name__} is frozen: {name} cannot be set "
                                 "(make new settings from new values)")
        object.__setattr__(self, name, value)


class MonitorSettings(FrozenAfterInit):
    """Validated monitor parameters (the node's ROS parameters, or a node config file read
    for an offline replay) and what is built from them; raises BridgeModalError naming the
    parameter and the value. Frozen: new values make new settings. Each attribute named like
    a parameter holds that parameter (see ``bridge_modal.interface``); ``bridge``, ``classes``
    and ``health`` are built from several."""

    bridge: Bridge
    modes: int
    classes: dict[str, dict[str, float]]
    default_vehicle_class: str
    max_solve_rate_hz: float
    position_tolerance_m: float
    warn_deviation_percent: float
    error_deviation_percent: float
    measurement_timeout_s: float
    measurement_window_s: float
    record_path: str
    bridge_id: str
    history_file: str
    temperature_timeout_s: float
    health: HealthSettings

    def __init__(self, values: Mapping[str, object], bases: Sequence = ()):
        # ``bases``: folders of the config or params files the values came from, where a
        # relative file parameter is also looked for (``io.paths.resolve_file``).
        values = {**DEFAULTS, **values}
        num, text = partial(_number, values), partial(_text, values)
        spans, ei, mass = (_floats(values, k) for k in (
            "bridge.spans", "bridge.flexural_rigidity", "bridge.mass_per_length"))
        self.bridge = check_bridge(Bridge(spans=spans, flexural_rigidity=ei,
                                          mass_per_length=mass))
        modes = values["modes"]
        if not isinstance(modes, int) or isinstance(modes, bool) or \
                not RANGES["modes"][0] <= modes <= RANGES["modes"][1]:
            raise BridgeModalError(f"modes: must be an integer in 1…100, got {modes!r}")
        self.modes = modes
        path = text("vehicle_classes_file")
        if path:
            path = str(resolve_file(path, "vehicle_classes_file", bases))
        self.classes = load_vehicle_classes(path) if path else {}
        default = text("default_vehicle_class")
        if default and default not in self.classes:
            raise BridgeModalError(f"default_vehicle_class: {default!r} is not in "
                                   f"vehicle_classes_file {path!r}")
        self.default_vehicle_class = default
        for name in ("max_solve_rate_hz", "position_tolerance_m", "warn_deviation_percent",
                     "error_deviation_percent", "measurement_timeout_s", "measurement_window_s",
                     "temperature_timeout_s"):
            setattr(self, name, num(name))
        if self.error_deviation_percent < self.warn_deviation_percent:
            raise BridgeModalError(
                f"error_deviation_percent: must be ≥ warn_deviation_percent "
                f"({self.warn_deviation_percent:g}), got {self.error_deviation_percent:g}")
        self.record_path = text("record_path")
        bid = values["bridge_id"]
        if not isinstance(bid, str) or len(bid) > 200 or not bid.isprintable():
            raise BridgeModalError(f"bridge_id: expected printable text of at most 200 "
                                   f"characters, got {bid!r}")
        self.bridge_id = bid
        hist = values["history_file"]
        if not isinstance(hist, str):
            raise BridgeModalError(f"history_file: expected a path, got {hist!r}")
        self.history_file = hist
        persistence = values["alarm_persistence"]
        if not (isinstance(persistence, (list, tuple)) and len(persistence) == 2 and
                all(isinstance(v, int) and not isinstance(v, bool) for v in persistence)):
            raise BridgeModalError(f"alarm_persistence: expected [k, n] (alarm when k of the "
                                   f"last n windows exceed), got {persistence!r}")
        self.health = HealthSettings(
            baseline_file=text("baseline_file"), model=text("baseline_model"),
            factors=_whole(values, "baseline_factors"),
            false_alarm_days=num("false_alarm_days"),
            k=int(persistence[0]), n=int(persistence[1]),
            ewma_lambda=num("ewma_lambda"),
            training_windows=_whole(values, "baseline_training_windows"),
            bridge=bridge_fingerprint(self.bridge), modes=self.modes).check()
        self._freeze()

    def with_baseline_file(self, path: str) -> "MonitorSettings":
        """The same settings with the baseline kept at ``path`` (a command's ``--baseline``)."""
        new = copy.copy(self)
        object.__setattr__(new, "health", replace(self.health, baseline_file=str(path)))
        return new
