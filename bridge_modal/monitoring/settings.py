"""The monitor's parameters: defaults, ranges, and their validation (node parameters
or a node config file), with what is built from them."""

from __future__ import annotations

import math
from typing import Mapping, Sequence


from bridge_modal.core.model import Bridge
from bridge_modal.errors import BridgeModalError
from bridge_modal.io.paths import resolve_file
from bridge_modal.io.plausible import check_bridge
from bridge_modal.io.scenario import load_vehicle_classes
from bridge_modal.monitoring.health import MAX_TRAINING, HealthSettings


#: Defaults of the monitor's parameters (the bridge has none: it must be given).
DEFAULTS: dict[str, object] = {
    "bridge.spans": None, "bridge.flexural_rigidity": None, "bridge.mass_per_length": None,
    "modes": 5, "vehicle_classes_file": "", "default_vehicle_class": "",
    "max_solve_rate_hz": 20.0, "position_tolerance_m": 0.05, "warn_deviation_percent": 1.0,
    "error_deviation_percent": 3.0, "measurement_timeout_s": 10.0, "record_path": "",
    "measurement_window_s": 0.0,
    "baseline_file": "", "baseline_model": "temperature", "baseline_factors": 1,
    "false_alarm_days": 30.0, "alarm_persistence": [2, 3], "ewma_lambda": 0.1,
    "baseline_training_windows": 0,
    "temperature_timeout_s": 3600.0, "bridge_id": "", "history_file": "",
}

#: The longest measurement window the monitor keeps predictions for (s): two hours.
MAX_WINDOW_S = 7200.0

#: Allowed range of each numeric parameter: (low, high, low excluded). One table for the
#: validation here and the node's parameter descriptors (``ros param describe`` shows it and
#: rclpy refuses a value outside it before the node sees it).
RANGES: dict[str, tuple[float, float, bool]] = {
    "modes": (1, 100, False),
    "max_solve_rate_hz": (0.0, 1000.0, True),
    "position_tolerance_m": (0.0, 10.0, False),
    "warn_deviation_percent": (0.0, 100.0, True),
    "error_deviation_percent": (0.0, 100.0, True),
    "measurement_timeout_s": (0.0, 86400.0, True),
    "measurement_window_s": (0.0, MAX_WINDOW_S, False),
    "temperature_timeout_s": (0.0, 7 * 86400.0, True),
    "false_alarm_days": (0.0, 36500.0, True),
    "ewma_lambda": (0.0, 0.99, False),
    "baseline_factors": (1, 99, False),
    "baseline_training_windows": (0, MAX_TRAINING, False),
}


def bridge_fingerprint(bridge: Bridge) -> dict:
    """What identifies a bridge in a baseline file: spans (m), EI (N·m²), m (kg/m) per span."""
    return {"spans": [float(v) for v in bridge.spans],
            "flexural_rigidity": [float(v) for v in bridge.flexural_rigidity],
            "mass_per_length": [float(v) for v in bridge.mass_per_length]}


class MonitorSettings:
    """Validated monitor parameters (the node's ROS parameters, or a node config file read
    for an offline replay) and what is built from them; raises BridgeModalError naming the
    parameter and the value."""

    def __init__(self, values: Mapping[str, object], bases: Sequence = ()):
        # ``bases``: folders of the config or params files the values came from, where a
        # relative file parameter is also looked for (``io.paths.resolve_file``).
        values = {**DEFAULTS, **values}
        def num(name: str) -> float:
            v = values[name]
            lo, hi, strict = RANGES[name]
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) \
                    or (v <= lo if strict else v < lo) or v > hi:
                raise BridgeModalError(f"{name}: must be in {'(' if strict else '['}{lo:g}, "
                                       f"{hi:g}], got {v!r}")
            return float(v)

        for key in ("bridge.spans", "bridge.flexural_rigidity", "bridge.mass_per_length"):
            if values.get(key) is None:
                raise BridgeModalError(f"{key}: parameter not set")
        self.bridge = check_bridge(Bridge(
            spans=tuple(values["bridge.spans"]),
            flexural_rigidity=tuple(values["bridge.flexural_rigidity"]),
            mass_per_length=tuple(values["bridge.mass_per_length"])))
        modes = values["modes"]
        if not isinstance(modes, int) or isinstance(modes, bool) or \
                not RANGES["modes"][0] <= modes <= RANGES["modes"][1]:
            raise BridgeModalError(f"modes: must be an integer in 1…100, got {modes!r}")
        self.modes = modes
        path = values["vehicle_classes_file"]
        if path:
            path = resolve_file(str(path), "vehicle_classes_file", bases)
        self.classes = load_vehicle_classes(path) if path else {}
        self.default_class = values["default_vehicle_class"]
        if self.default_class and self.default_class not in self.classes:
            raise BridgeModalError(f"default_vehicle_class: {self.default_class!r} is not in "
                                   f"vehicle_classes_file {path!r}")
        self.max_rate = num("max_solve_rate_hz")
        self.tolerance = num("position_tolerance_m")
        self.warn = num("warn_deviation_percent")
        self.error = num("error_deviation_percent")
        if self.error < self.warn:
            raise BridgeModalError(f"error_deviation_percent: must be ≥ warn_deviation_percent "
                                   f"({self.warn:g}), got {self.error:g}")
        self.timeout = num("measurement_timeout_s")
        self.window = num("measurement_window_s")
        self.record_path = values["record_path"]
        bid = values["bridge_id"]
        if not isinstance(bid, str) or len(bid) > 200 or not bid.isprintable():
            raise BridgeModalError(f"bridge_id: expected printable text of at most 200 "
                                   f"characters, got {bid!r}")
        self.bridge_id = bid
        hist = values["history_file"]
        if not isinstance(hist, str):
            raise BridgeModalError(f"history_file: expected a path, got {hist!r}")
        self.history_file = hist
        self.temperature_timeout = num("temperature_timeout_s")
        persistence = values["alarm_persistence"]
        if not (isinstance(persistence, (list, tuple)) and len(persistence) == 2 and
                all(isinstance(v, int) and not isinstance(v, bool) for v in persistence)):
            raise BridgeModalError(f"alarm_persistence: expected [k, n] (alarm when k of the "
                                   f"last n windows exceed), got {persistence!r}")
        for key, kind in (("baseline_file", str), ("baseline_model", str),
                          ("baseline_factors", int), ("baseline_training_windows", int)):
            if not isinstance(values[key], kind) or isinstance(values[key], bool):
                raise BridgeModalError(f"{key}: expected {kind.__name__}, got "
                                       f"{values[key]!r}")
        self.health = HealthSettings(
            baseline_file=values["baseline_file"], model=values["baseline_model"],
            factors=values["baseline_factors"], false_alarm_days=num("false_alarm_days"),
            k=int(persistence[0]), n=int(persistence[1]),
            ewma_lambda=num("ewma_lambda"),
            training_windows=values["baseline_training_windows"],
            bridge=bridge_fingerprint(self.bridge), modes=self.modes).check()
