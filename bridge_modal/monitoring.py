"""Online monitoring logic, free of ROS: traffic state → loaded-bridge prediction → comparison
with measured frequencies. The ROS node (``bridge_modal.ros.node``) only converts messages to
these calls and the results back to messages; everything here takes time as an argument, so a
replay gives the same answers as the live run.

* :class:`TrafficState` keeps what the traffic system has said: vehicle parameters per id
  (explicit keys and/or a named class) and the latest layout (positions of wheel 1). It decides
  whether a new layout really changed (entered, left, moved more than the tolerance, or
  re-parametrised) and turns it into a :class:`~bridge_modal.core.model.Scenario`.
* :class:`Predictor` solves the loaded bridge for the lowest ``modes`` bridge-dominated
  frequencies, warm-starting from its previous solve.
* :func:`compare` matches measured frequencies to predicted ones and grades each mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from bridge_modal.core.indices import traffic_compensated, viinf_percent
from bridge_modal.core.model import VEHICLE_PARAMETER_KEYS, Bridge, Scenario, Vehicle
from bridge_modal.core.results import ModalResult
from bridge_modal.errors import BridgeModalError
from bridge_modal.solver import solve

#: At most this many vehicles in one layout message (a traffic system gone wrong).
MAX_VEHICLES = 1000


def parse_parameters(vid: str, values: Mapping[str, str], classes: Mapping[str, dict]
                     ) -> dict[str, float]:
    """Vehicle parameters from key/value strings (scenario keys, SI decimal strings) and/or a
    ``class`` naming an entry of ``classes``; explicit keys override the class."""
    params: dict[str, float] = {}
    unknown = [k for k in values if k not in VEHICLE_PARAMETER_KEYS and k != "class"]
    if unknown:
        raise BridgeModalError(f"vehicle {vid!r}: unknown parameter key {unknown[0]!r}")
    if "class" in values:
        name = values["class"]
        if name not in classes:
            raise BridgeModalError(f"vehicle {vid!r}: class: unknown vehicle class {name!r}")
        params.update(classes[name])
    for key in VEHICLE_PARAMETER_KEYS:
        if key in values:
            text = values[key]
            try:
                params[key] = float(text)
            except (TypeError, ValueError):
                raise BridgeModalError(
                    f"vehicle {vid!r}: {key}: expected a decimal number, got {text!r}") from None
    missing = [k for k in VEHICLE_PARAMETER_KEYS if k not in params]
    if missing:
        raise BridgeModalError(f"vehicle {vid!r}: missing parameter {missing[0]!r} "
                               "(give it, or a class)")
    Vehicle(id=vid, x=0.0, **params)          # validates every value, naming the field
    return params


@dataclass
class TrafficState:
    """What the traffic system has told us, and the layout last solved.

    Attributes:
        bridge: the bridge.
        classes: named vehicle parameter sets.
        default_class: used for vehicles whose parameters never arrived ("" = none).
        position_tolerance_m: a vehicle moving less than this is not a new layout.
    """

    bridge: Bridge
    classes: Mapping[str, dict] = field(default_factory=dict)
    default_class: str = ""
    position_tolerance_m: float = 0.05
    params: dict[str, dict[str, float]] = field(default_factory=dict)
    _solved: dict[str, tuple[float, tuple]] | None = None

    def update_parameters(self, vid: str, values: Mapping[str, str]) -> None:
        """Record a vehicle's parameters (raises BridgeModalError, recording nothing, if bad)."""
        if not isinstance(vid, str) or not vid:
            raise BridgeModalError("vehicle parameters: status name (vehicle id) is empty")
        self.params[vid] = parse_parameters(vid, values, self.classes)

    def scenario(self, names: Sequence[str], positions: Sequence[float]) -> Scenario:
        """The scenario of a layout message (raises BridgeModalError naming the problem)."""
        names, positions = list(names), list(positions)
        if len(names) != len(positions):
            raise BridgeModalError(f"vehicle positions: {len(names)} names but "
                                   f"{len(positions)} positions")
        if len(names) > MAX_VEHICLES:
            raise BridgeModalError(f"vehicle positions: {len(names)} vehicles in one layout "
                                   f"(at most {MAX_VEHICLES})")
        seen: set[str] = set()
        vehicles = []
        for vid, x in zip(names, positions):
            if not vid:
                raise BridgeModalError("vehicle positions: empty vehicle id")
            if vid in seen:
                raise BridgeModalError(f"vehicle positions: duplicate id {vid!r}")
            seen.add(vid)
            if not math.isfinite(x):
                raise BridgeModalError(f"vehicle {vid!r}: x: must be finite, got {x!r}")
            params = self.params.get(vid)
            if params is None:
                if not self.default_class:
                    raise BridgeModalError(f"vehicle {vid!r}: no parameters received and no "
                                           "default_vehicle_class")
                params = self.classes[self.default_class]
            vehicles.append(Vehicle(id=vid, x=float(x), **params))
        return Scenario(self.bridge, tuple(vehicles))

    def changed(self, scenario: Scenario) -> bool:
        """Whether ``scenario`` differs from the layout last solved: a vehicle entered, left,
        moved more than the tolerance, or has other parameters."""
        if self._solved is None:
            return True
        now = {v.id: (v.x, v.parameter_key) for v in scenario.vehicles}
        if now.keys() != self._solved.keys():
            return True
        for vid, (x, p) in now.items():
            x0, p0 = self._solved[vid]
            if p != p0 or abs(x - x0) > self.position_tolerance_m:
                return True
        return False

    def mark_solved(self, scenario: Scenario) -> None:
        """Remember ``scenario`` as the layout of the current prediction."""
        self._solved = {v.id: (v.x, v.parameter_key) for v in scenario.vehicles}


@dataclass(frozen=True)
class Prediction:
    """The loaded bridge now.

    Attributes:
        stamp_s: time of the layout (s, from the message header).
        predicted_hz: the lowest bridge-dominated loaded frequencies, ascending (Hz).
        bare_hz: the same modes of the bare bridge (Hz).
        result: the full modal result.
        solve_time_s: how long the solve took (s).
    """

    stamp_s: float
    predicted_hz: tuple[float, ...]
    bare_hz: tuple[float, ...]
    result: ModalResult
    solve_time_s: float


class Predictor:
    """Solves layouts for the lowest ``modes`` bridge-dominated frequencies, warm-started.

    Traffic moves a bridge frequency by a few per cent, so each loaded bridge mode is sought in
    a window of ±``window`` around its bare value: only the roots there (bridge modes and any
    vehicle mode that strays in) are found and classified, each window proved complete by the
    count. If a window holds fewer bridge-dominated modes than bare ones, one window over the
    whole band (0.7 × the first to 1.3 × the last bare frequency) is solved, and only if that
    fails too the full spectrum up to the highest wanted mode."""

    def __init__(self, bridge: Bridge, modes: int, window: float = 0.1):
        self.bridge = bridge
        self.modes = modes
        bare = solve(Scenario(bridge), modes=modes)
        self.bare_hz = tuple(float(f) for f in bare.frequencies_hz)
        # Windows around the bare frequencies, merged where they overlap.
        wins: list[list[float]] = []
        for f in self.bare_hz:
            lo, hi = f * (1 - window), f * (1 + window)
            if wins and lo <= wins[-1][1]:
                wins[-1][1] = hi
            else:
                wins.append([lo, hi])
        self.windows_hz = [tuple(w) for w in wins]
        self._bare_per_window = [sum(lo <= f <= hi for f in self.bare_hz)
                                 for lo, hi in self.windows_hz]
        self._last: ModalResult | None = None

    def predict(self, scenario: Scenario) -> tuple[tuple[float, ...], ModalResult]:
        """(predicted bridge frequencies in Hz, result) for ``scenario``."""
        result = solve(scenario, windows_hz=self.windows_hz, warm_start=self._last, n_samples=2)
        f = result.bridge_frequencies_hz
        if result.count_verified and all(
                np.count_nonzero((f >= lo) & (f <= hi)) >= n
                for (lo, hi), n in zip(self.windows_hz, self._bare_per_window)):
            # Every window holds at least as many bridge modes as the bare bridge has there
            # (a neighbouring bare mode may have moved in, too): the lowest ones are the answer.
            self._last = result
            return tuple(float(x) for x in f[:self.modes]), result
        # One window over the whole band next: it still skips the clusters of vehicle modes far
        # below the first bridge mode, which are most of the cost of a full solve.
        lo, hi = self.bare_hz[0] * 0.7, self.bare_hz[-1] * 1.3
        result = solve(scenario, windows_hz=[(lo, hi)], n_samples=2)
        f = result.bridge_frequencies_hz
        if result.count_verified and f.size >= self.modes:
            self._last = result
            return tuple(float(x) for x in f[:self.modes]), result
        fmax = hi
        for _ in range(8):
            result = solve(scenario, max_frequency_hz=fmax, n_samples=2)
            f = result.bridge_frequencies_hz
            if f.size >= self.modes:
                break
            fmax *= 1.5
        self._last = result
        return tuple(float(x) for x in f[:self.modes]), result


@dataclass(frozen=True)
class ModeStatus:
    """One predicted mode compared with the measurements.

    Attributes:
        index: 1-based mode number among bridge-dominated modes.
        predicted_hz, bare_hz: predicted loaded and bare-bridge frequency (Hz).
        traffic_shift_percent: (predicted − bare)/bare × 100 (the paper's VIINF for mode 1).
        measured_hz: matched measured frequency (NaN if none matched or stale).
        deviation_percent: (measured − predicted)/predicted × 100 (NaN if none).
        compensated_hz: measured × bare ÷ predicted, the figure to trend for damage (NaN).
        level: "OK", "WARN", "ERROR" or "STALE".
    """

    index: int
    predicted_hz: float
    bare_hz: float
    traffic_shift_percent: float
    measured_hz: float
    deviation_percent: float
    compensated_hz: float
    level: str


def validate_measured(values: Sequence[float]) -> np.ndarray:
    """Measured frequencies (Hz): finite, positive, ascending, or BridgeModalError."""
    f = np.asarray(list(values), dtype=float)
    if f.size and not np.all(np.isfinite(f)):
        raise BridgeModalError(f"measured frequencies: must be finite, got {f.tolist()}")
    if f.size and np.any(f <= 0):
        raise BridgeModalError(f"measured frequencies: must be > 0 Hz, got {f.tolist()}")
    if np.any(np.diff(f) < 0):
        raise BridgeModalError(f"measured frequencies: must be ascending, got {f.tolist()}")
    return f


def compare(predicted_hz: Sequence[float], bare_hz: Sequence[float], measured_hz: np.ndarray,
            measured_age_s: float, *, warn_percent: float, error_percent: float,
            timeout_s: float, match_percent: float = 15.0) -> list[ModeStatus]:
    """Grade each predicted mode against the nearest measured frequency.

    A measurement matches a predicted mode when it lies within ``match_percent`` of it (each
    measurement used once, nearest first). Level by |deviation|: ERROR ≥ error, WARN ≥ warn,
    else OK; STALE when the last measurement is older than ``timeout_s`` (or none arrived).
    """
    out = []
    fresh = measured_hz is not None and measured_age_s <= timeout_s
    used: set[int] = set()
    for i, (p, b) in enumerate(zip(predicted_hz, bare_hz), 1):
        m = dev = comp = math.nan
        level = "STALE"
        if fresh and measured_hz.size:
            d = np.abs(measured_hz - p) / p * 100.0
            for j in np.argsort(d):
                if int(j) not in used and d[j] <= match_percent:
                    used.add(int(j))
                    m = float(measured_hz[j])
                    break
            if math.isnan(m):
                level = "WARN"          # no measured frequency near this prediction
            else:
                dev = (m - p) / p * 100.0
                comp = traffic_compensated(m, b, p)
                level = ("ERROR" if abs(dev) >= error_percent else
                         "WARN" if abs(dev) >= warn_percent else "OK")
        out.append(ModeStatus(i, float(p), float(b), viinf_percent(p, b), m, dev, comp, level))
    return out
