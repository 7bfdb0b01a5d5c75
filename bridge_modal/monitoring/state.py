"""The monitor's state machine, free of ROS: traffic state → loaded-bridge prediction → comparison
with measured frequencies. The ROS node (``bridge_modal.ros.node``) only converts messages to
these calls and the results back to messages; everything here takes time as an argument, so a
replay gives the same answers as the live run.

* :class:`TrafficState` keeps what the traffic system has said: vehicle parameters per id
  (explicit keys and/or a named class) and the latest layout (positions of wheel 1). It decides
  whether a new layout really changed (entered, left, moved more than the tolerance, or
  re-parametrised) and turns it into a :class:`~bridge_modal.core.model.Scenario`.
* :class:`Predictor` solves the loaded bridge for the loaded counterparts of the lowest
  ``modes`` bare bridge modes (tracked by deck shape), warm-starting from its previous solve.
* :class:`PredictionHistory` keeps the predictions of the last minutes, so that a measurement
  identified over a window [t_end − T, t_end] (an OMA window holds hundreds of vehicle
  crossings) is compared with the time-weighted mean of the prediction over that window, not
  with the layout of the instant it arrived.
* :func:`compare` matches measured frequencies to the prediction of their moment (or window)
  and grades each mode; :func:`diagnostics_report` is the content of the node's /diagnostics.
* :class:`MonitorSettings` validates the monitor's parameters (node or config file).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from bridge_modal.core.indices import traffic_compensated, viinf_percent
from bridge_modal.core.model import VEHICLE_PARAMETER_KEYS, Bridge, Scenario, Vehicle
from bridge_modal.core.results import ModalResult, deflections_at
from bridge_modal.core.tracking import Tracker
from bridge_modal.errors import BridgeModalError
from bridge_modal.io.identified import parse_identified
from bridge_modal.io.paths import resolve_file
from bridge_modal.io.plausible import check_bridge, check_vehicle
from bridge_modal.io.scenario import load_vehicle_classes
from bridge_modal.levels import Level
from bridge_modal.monitoring.health import (MAX_TRAINING, Assessment, HealthMonitor,
                                           HealthSettings)
from bridge_modal.monitoring.locator import SpanEstimate, SpanTracker
from bridge_modal.monitoring.temperature import TemperatureHistory
from bridge_modal.oma.tracking import match_modes
from bridge_modal.solver import solve

#: At most this many vehicles in one layout message (a traffic system gone wrong).
MAX_VEHICLES = 1000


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
#: At most this many predictions are kept (a bound on memory whatever the solve rate).
MAX_HISTORY = 200_000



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



def parse_parameters(vid: str, values: Mapping[str, str], classes: Mapping[str, dict],
                     notes: list[str] | None = None) -> dict[str, float]:
    """Vehicle parameters from key/value strings (scenario keys, SI decimal strings) and/or a
    ``class`` naming an entry of ``classes``; explicit keys override the class. A value the
    solver handles but road vehicles do not have is solved, and said in ``notes`` (or warned
    about: ``io.plausible``)."""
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
    check_vehicle(Vehicle(id=vid, x=0.0, **params), notes)   # validates every value, naming it
    return params


#: A vehicle is reported as modelled by the default class only after this long without its
#: parameters (stamp time, s).
DEFAULT_GRACE_S = 1.0
#: Layout stamps whose median is the clock that forgetting goes by.
STAMP_MEDIAN = 5


@dataclass
class TrafficState:
    """What the traffic system has told us, and the layout last solved.

    Attributes:
        bridge: the bridge.
        classes: named vehicle parameter sets.
        default_class: used for vehicles whose parameters never arrived ("" = none).
        position_tolerance_m: a vehicle moving less than this is not a new layout.
        forget_after_s: a vehicle neither announced nor in a layout for this long (stamp time,
            s) is forgotten, so that years of traffic do not grow the node; classes are kept.
        defaulted: the vehicles modelled as ``default_class`` because no parameters came for
            them (until they come); :meth:`take_new_defaults` lists each once, for a log line,
            once it has gone DEFAULT_GRACE_S without them.
    """

    bridge: Bridge
    classes: Mapping[str, dict] = field(default_factory=dict)
    default_class: str = ""
    position_tolerance_m: float = 0.05
    forget_after_s: float = 3600.0
    params: dict[str, dict[str, float]] = field(default_factory=dict)
    _solved: dict[str, tuple[float, tuple]] | None = None
    _seen: dict[str, float] = field(default_factory=dict)
    _pruned_at: float = -math.inf
    defaulted: set[str] = field(default_factory=set)
    _new_defaults: dict[str, float] = field(default_factory=dict)
    _templates: dict[str, tuple[dict, Vehicle]] = field(default_factory=dict)
    _stamps: deque = field(default_factory=lambda: deque(maxlen=STAMP_MEDIAN))
    #: What the last layout's stamp said that is worth a WARN ("" when nothing).
    stamp_note: str = ""
    #: Values beyond road vehicles announced since the caller last took them (one line each).
    unusual: list[str] = field(default_factory=list)

    def clock_s(self, stamp_s: float) -> float:
        """The stamp time that forgetting goes by, after a layout stamped ``stamp_s``: the
        median of the last :data:`STAMP_MEDIAN` layout stamps, so that one stamp far ahead
        (a traffic system's clock glitch) neither forgets every announced vehicle nor stops
        the pruning until the stamps catch up; a real jump moves it after a few layouts."""
        self._stamps.append(float(stamp_s))
        clock = float(np.median(self._stamps))
        self.stamp_note = ""
        if abs(stamp_s - clock) > self.forget_after_s:
            self.stamp_note = (f"layout stamp {stamp_s:.3f} s is {stamp_s - clock:+.0f} s off "
                               f"the recent layouts' ({clock:.3f} s): not used to forget "
                               "vehicles until more layouts agree")
        if clock < self._pruned_at:
            self._pruned_at = clock        # stamps went back: prune again from there
        return clock

    def update_parameters(self, vid: str, values: Mapping[str, str],
                          stamp_s: float | None = None) -> None:
        """Record a vehicle's parameters (raises BridgeModalError, recording nothing, if bad);
        ``stamp_s``: the newest layout's stamp (s) when they came, if any (announcements often
        carry no stamp of their own), for forgetting the vehicle later."""
        if not isinstance(vid, str) or not vid:
            raise BridgeModalError("vehicle parameters: status name (vehicle id) is empty")
        before = self.params.get(vid)
        notes: list[str] = []
        self.params[vid] = parse_parameters(vid, values, self.classes, notes)
        if notes and before != self.params[vid]:
            self.unusual.extend(notes)          # said once per new parameter set
        self.defaulted.discard(vid)
        self._new_defaults.pop(vid, None)
        if stamp_s is not None:
            # Seen by the forgetting clock, not a raw stamp that may be far ahead.
            self._seen[vid] = float(np.median(self._stamps)) if self._stamps else stamp_s

    def take_new_defaults(self, now_s: float | None = None) -> list[str]:
        """Vehicles modelled as the default class for DEFAULT_GRACE_S (stamp time, s) without
        their parameters coming, each once; with ``now_s`` None, all that fell back so far.

        A traffic system announces a vehicle on one topic and reports it on another, so over
        DDS its first position can overtake its announcement by a few milliseconds: only a
        vehicle still without parameters after the grace is worth a log line."""
        due = [v for v, t in self._new_defaults.items()
               if now_s is None or now_s - t >= DEFAULT_GRACE_S]
        for v in due:
            del self._new_defaults[v]
        return due

    def _forget(self, now_s: float) -> None:
        """Drop vehicles not seen for ``forget_after_s`` (checked once a minute of stamps)."""
        if now_s - self._pruned_at < 60.0:
            return
        self._pruned_at = now_s
        for v in self.params:              # announced before any layout: counted from now
            self._seen.setdefault(v, now_s)
        old = [v for v, t in self._seen.items() if now_s - t > self.forget_after_s]
        for v in old:
            del self._seen[v]
            self.params.pop(v, None)
            self._templates.pop(v, None)
            self.defaulted.discard(v)
            self._new_defaults.pop(v, None)

    def scenario(self, names: Sequence[str], positions: Sequence[float],
                 stamp_s: float | None = None) -> Scenario:
        """The scenario of a layout message (raises BridgeModalError naming the problem);
        ``stamp_s``: the layout's time (s), which keeps its vehicles remembered."""
        names, positions = list(names), list(positions)
        if stamp_s is not None:
            clock = self.clock_s(stamp_s)
            for vid in names:
                self._seen[vid] = clock
            self._forget(clock)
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
                if vid not in self.defaulted:
                    self.defaulted.add(vid)
                    self._new_defaults[vid] = -math.inf if stamp_s is None else stamp_s
            # One validated vehicle per id and parameter set, moved for each layout.
            made = self._templates.get(vid)
            if made is None or made[0] is not params:
                made = self._templates[vid] = (params, Vehicle(id=vid, x=0.0, **params))
            vehicles.append(made[1].moved_to(float(x)))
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


class SolveSchedule:
    """When the solver takes the pending layout: the rate cap, in phase with the input.

    At most ``max_rate_hz`` solves start per second. Once the interval since the last start
    has passed, a pending layout that arrived less than :attr:`FRESH` input periods ago is
    solved at once. An older one is about to be superseded — traffic systems publish layouts
    periodically — so its successor is awaited, until the successor's due time plus
    :attr:`SLACK` periods at most, and then the newest layout is solved. Solving the stale
    layout instead would publish, at the same CPU cost, a prediction for a moment that is
    already a period old. A layout a measurement waits for is solved without waiting (the
    measurement is judged against its own moment). A layout without successor (the end of a
    burst) waits at most 1 + SLACK periods; with no period known yet (fewer than two arrivals)
    nothing waits.
    The input period is the median of the last :attr:`HISTORY` arrival intervals.

    Times are seconds on any monotonic clock, passed in (this class never reads a clock).
    """

    FRESH = 0.25
    SLACK = 0.25
    HISTORY = 16

    def __init__(self, max_rate_hz: float):
        self.max_rate_hz = float(max_rate_hz)
        self._intervals: list[float] = []
        self._arrival: float | None = None
        self._last_start = -math.inf

    @property
    def period_s(self) -> float | None:
        """The input period (s), or None before two periodic arrivals."""
        if not self._intervals:
            return None
        return float(np.median(self._intervals))

    def arrived(self, now_s: float, periodic: bool = True) -> None:
        """A layout arrived at ``now_s``; ``periodic`` False for one that is not part of the
        input stream (a layout re-tried after new vehicle parameters)."""
        if periodic and self._arrival is not None and now_s > self._arrival:
            self._intervals.append(now_s - self._arrival)
            del self._intervals[:-self.HISTORY]
        self._arrival = now_s

    def wait_s(self, now_s: float, urgent: bool = False) -> float:
        """How long (s) to wait before taking the pending layout; 0: take it now. ``urgent``:
        the pending layout must not be superseded (a measurement waits for it), so only the
        cap applies."""
        left = self._last_start + 1.0 / self.max_rate_hz - now_s
        if left > 0:
            return left
        period = self.period_s
        if urgent or period is None or self._arrival is None or \
                now_s - self._arrival <= self.FRESH * period:
            return 0.0
        return max(self._arrival + (1.0 + self.SLACK) * period - now_s, 0.0)

    def started(self, now_s: float) -> None:
        """A solve started at ``now_s``."""
        self._last_start = now_s


@dataclass(frozen=True)
class Prediction:
    """The loaded bridge now.

    Attributes:
        stamp_ns: time of the layout (integer ns, from the message header: kept exact, since
            float seconds are ~0.1 µs coarse at today's epoch).
        predicted_hz: loaded counterparts of the lowest bare bridge modes, ascending (Hz).
        bare_hz: the same modes of the bare bridge (Hz).
        result: the full modal result.
        solve_time_s: how long the solve took (s).
    """

    stamp_ns: int
    predicted_hz: tuple[float, ...]
    bare_hz: tuple[float, ...]
    result: ModalResult
    solve_time_s: float

    @property
    def stamp_s(self) -> float:
        """The layout's time in seconds (for window arithmetic; :attr:`stamp_ns` is exact)."""
        return self.stamp_ns * 1e-9


class Predictor:
    """Solves layouts for the loaded counterparts of the lowest ``modes`` bare bridge modes,
    warm-started.

    Each bare mode's loaded counterpart is the loaded mode carrying most of its deck shape
    (:func:`bridge_modal.core.tracking.track`), so a bridge mode that a heavy vehicle splits
    into several coupled modes is still found, and later modes do not move up a place.
    Traffic moves a bridge frequency by a few per cent, so the roots are sought in windows of
    ±``window`` around the bare values, each window proved complete by the count. If a bare
    mode has no counterpart there, one window over the whole band (0.6 × the first to 1.3 × the
    last bare frequency) is solved, and only if that fails too the full spectrum.
    Frequencies are returned ascending."""

    #: Deck points at which shapes are sampled for tracking (enough for the lowest ~10 modes
    #: of a few spans; the score is a ratio of integrals of smooth shapes).
    SAMPLES = 41

    def __init__(self, bridge: Bridge, modes: int, window: float = 0.1):
        self.bridge = bridge
        self.modes = modes
        bare = solve(Scenario(bridge), modes=modes, n_samples=self.SAMPLES)
        self._bare_modes = bare.modes
        self._bare_result = bare
        self._tracker = Tracker(bridge, bare.modes)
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
        self._last: ModalResult | None = None

    def bare_shapes_at(self, x_m: Sequence[float]) -> np.ndarray:
        """The bare modes' deck shapes at positions ``x_m`` (m), (positions, modes): what a
        loaded counterpart carries by construction (it is tracked by this shape)."""
        return deflections_at(self._bare_modes, x_m)

    def _answer(self, result: ModalResult) -> tuple[float, ...] | None:
        t = self._tracker.match(result.modes)
        if not (result.count_verified and t.complete):
            return None
        self._last = result
        return tuple(sorted(float(f) for f in t.frequencies_hz))

    def predict(self, scenario: Scenario) -> tuple[tuple[float, ...], ModalResult]:
        """(predicted frequencies in Hz, ascending, one per bare mode; result) for
        ``scenario``. Raises BridgeModalError if a bare mode has no loaded counterpart even
        in the full spectrum."""
        # An empty deck (nobody, or everybody off it) is the bare bridge: its frequencies are
        # the bare solve's, so that the traffic shift is 0 exactly, not the 1e-14 by which two
        # solves' roots differ.
        if not scenario.vehicles:
            return self.bare_hz, self._bare_result
        result = solve(scenario, windows_hz=self.windows_hz, warm_start=self._last,
                       n_samples=self.SAMPLES)
        if not result.vehicles_on_deck:
            return self.bare_hz, result
        answer = self._answer(result)
        if answer is None:
            # One window over the whole band: it still skips the clusters of vehicle modes far
            # below the first bridge mode, which are most of the cost of a full solve.
            lo, hi = self.bare_hz[0] * 0.6, self.bare_hz[-1] * 1.3
            result = solve(scenario, windows_hz=[(lo, hi)], n_samples=self.SAMPLES)
            answer = self._answer(result)
        if answer is None:
            result = solve(scenario, max_frequency_hz=self.bare_hz[-1] * 2.0,
                           n_samples=self.SAMPLES)
            answer = self._answer(result)
        if answer is None:
            raise BridgeModalError(
                "no loaded counterpart of every bare bridge mode up to "
                f"{self.bare_hz[-1] * 2.0:.4g} Hz (count verified: {result.count_verified})")
        return answer, result


@dataclass(frozen=True)
class WindowStats:
    """The prediction over a measurement window [start_s, end_s] (stamp time, s).

    Each prediction holds from its layout's stamp until the next one's (the layout is the
    traffic until the next report); the window's statistics weight each by the time it held,
    or — when the identifier sent the window's excitation profile — by the response energy
    during it (OMA sees the moments the deck rang hardest: ``oma/excitation.py``).

    Attributes:
        start_s, end_s: the window.
        mean_hz, min_hz, max_hz, std_hz: per mode, the weighted mean, the extremes and the
            weighted standard deviation of the predicted loaded frequency (Hz).
        coverage: the fraction of the window that predictions cover (0 before the first).
        layouts: predictions that held during the window.
        weighting: "time" or "excitation".
    """

    start_s: float
    end_s: float
    mean_hz: tuple[float, ...]
    min_hz: tuple[float, ...]
    max_hz: tuple[float, ...]
    std_hz: tuple[float, ...]
    coverage: float
    layouts: int
    weighting: str = "time"


class PredictionHistory:
    """The predictions of the last ``keep_s`` seconds (stamp time), for window comparisons.

    Times are passed in; nothing here reads a clock. Memory is bounded by ``keep_s`` and
    :data:`MAX_HISTORY` entries.
    """

    def __init__(self, keep_s: float):
        self.keep_s = float(keep_s)
        self._t: deque[float] = deque()
        self._f: deque[tuple[float, ...]] = deque()

    def __len__(self) -> int:
        return len(self._t)

    def add(self, stamp_s: float, predicted_hz: Sequence[float]) -> None:
        """Record the prediction for the layout stamped ``stamp_s`` (s); out-of-order stamps
        (older than the newest) are ignored. O(1) amortised."""
        if self._t and stamp_s < self._t[-1]:
            return
        if self._t and stamp_s == self._t[-1]:
            self._f[-1] = tuple(predicted_hz)
            return
        self._t.append(float(stamp_s))
        self._f.append(tuple(float(f) for f in predicted_hz))
        # Keep the newest prediction at or before the horizon: it holds into the horizon.
        horizon = self._t[-1] - self.keep_s
        while len(self._t) >= 2 and self._t[1] <= horizon:
            self._t.popleft()
            self._f.popleft()
        while len(self._t) > MAX_HISTORY:
            self._t.popleft()
            self._f.popleft()

    def window(self, start_s: float, end_s: float,
               weights: tuple[float, Sequence[float]] | None = None) -> WindowStats | None:
        """Statistics of the prediction over [start_s, end_s] (s), or None if no prediction
        held during it. A zero-length window is the prediction of that instant. ``weights``:
        (block s, values) — a piecewise-constant weight from ``start_s`` (the response's mean
        square per block); time beyond the last block weighs like the last block."""
        if not self._t or end_s < self._t[0]:
            return None
        t = np.fromiter(self._t, dtype=float, count=len(self._t))
        F = np.array(self._f)
        if end_s <= start_s:
            k = int(np.searchsorted(t, end_s, side="right")) - 1
            f = tuple(float(v) for v in F[k])
            return WindowStats(start_s, end_s, f, f, f, (0.0,) * len(f), 1.0, 1)
        lo = max(start_s, t[0])
        first = int(np.searchsorted(t, lo, side="right")) - 1
        last = int(np.searchsorted(t, end_s, side="right")) - 1
        edges = np.concatenate([[lo], t[first + 1:last + 1], [end_s]])
        w = np.diff(edges)
        Fw = F[first:last + 1]
        total = float(w.sum())
        if weights is not None and total > 0:
            return self._weighted(start_s, end_s, t, F, lo, first, total, weights)
        if total <= 0:
            f = tuple(float(v) for v in Fw[-1])
            return WindowStats(start_s, end_s, f, f, f, (0.0,) * len(f), 0.0, 1)
        mean = (w[:, None] * Fw).sum(axis=0) / total
        var = (w[:, None] * (Fw - mean) ** 2).sum(axis=0) / total
        tup = lambda a: tuple(float(v) for v in a)  # noqa: E731
        return WindowStats(start_s, end_s, tup(mean), tup(Fw.min(axis=0)), tup(Fw.max(axis=0)),
                           tup(np.sqrt(np.maximum(var, 0.0))), total / (end_s - start_s),
                           int(Fw.shape[0]))

    @staticmethod
    def _weighted(start_s, end_s, t, F, lo, first, total, weights) -> WindowStats:
        block, values = float(weights[0]), np.asarray(weights[1], float)
        # Segments: every change of prediction and every block edge inside [lo, end_s].
        cuts = start_s + block * np.arange(1, values.size)
        edges = np.unique(np.concatenate([[lo, end_s], t[(t > lo) & (t < end_s)],
                                          cuts[(cuts > lo) & (cuts < end_s)]]))
        mid = 0.5 * (edges[:-1] + edges[1:])
        dur = np.diff(edges)
        k = np.searchsorted(t, mid, side="right") - 1
        b = np.clip(((mid - start_s) // block).astype(int), 0, values.size - 1)
        w = dur * values[b]
        Fw = F[k]
        if not w.sum() > 0:
            w = dur
        mean = (w[:, None] * Fw).sum(axis=0) / w.sum()
        var = (w[:, None] * (Fw - mean) ** 2).sum(axis=0) / w.sum()
        held = F[first:k[-1] + 1]
        tup = lambda a: tuple(float(v) for v in a)  # noqa: E731
        return WindowStats(start_s, end_s, tup(mean), tup(held.min(axis=0)),
                           tup(held.max(axis=0)), tup(np.sqrt(np.maximum(var, 0.0))),
                           total / (end_s - start_s), int(held.shape[0]), "excitation")


class WindowedMeasurements:
    """Which prediction a windowed measurement is compared with; shared by the node and the
    offline replay (times passed in, stamp time in s).

    A measurement from the identifier's stamped output (``modal/identified_modes``) carries its
    window; a plain array (``modal/measured_frequencies``) covers ``measurement_window_s``
    before the newest layout's stamp when that parameter is > 0 (0: the old instantaneous
    comparison, handled by the caller). While stamped measurements keep arriving (within
    ``measurement_timeout_s``), plain arrays are their duplicates and are ignored.
    """

    KEEP_S = 3600.0

    def __init__(self, settings: MonitorSettings):
        self.settings = settings
        self.history = PredictionHistory(max(self.KEEP_S, 1.5 * settings.window))
        self._stamped_at: float | None = None

    def predicted(self, stamp_s: float, predicted_hz: Sequence[float]) -> None:
        """A solve of the layout stamped ``stamp_s`` (s)."""
        self.history.add(stamp_s, predicted_hz)

    def plain_is_windowed(self, now_s: float) -> bool:
        """Whether a plain array arriving at ``now_s`` is judged over a window (else it is
        compared instantaneously by the caller)."""
        return self.settings.window > 0 or self._recent(now_s)

    def _recent(self, now_s: float) -> bool:
        return self._stamped_at is not None and now_s - self._stamped_at <= self.settings.timeout

    def plain(self, layout_stamp_s: float, now_s: float) -> WindowStats | None:
        """The window of a plain array (None: ignore it — a duplicate of stamped output, or
        no prediction covers its window yet)."""
        if self._recent(now_s):
            return None
        T = self.settings.window
        return self.history.window(layout_stamp_s - T, layout_stamp_s)

    def stamped(self, start_s: float, end_s: float, now_s: float,
                weights: tuple[float, Sequence[float]] | None = None) -> WindowStats | None:
        """The window of an identified-modes message (None if no prediction covers it);
        ``weights``: its excitation profile (see :meth:`PredictionHistory.window`)."""
        self._stamped_at = now_s
        return self.history.window(start_s, end_s, weights)


class MeasurementState:
    """The monitor's measurement side, one state machine for the node and the offline replay
    (times passed in: the node's clock or a bag's log time, s).

    * a plain measured array is judged against the layout of its moment: the newest layout
      received (stamp ``layout_s``). If that layout is not solved yet it *waits* for the solve
      that covers it (:meth:`solved`); until then the previous comparison stands. With
      ``measurement_window_s`` > 0, or while stamped windows arrive, it is judged over its
      window instead (:class:`WindowedMeasurements`);
    * an identified-modes message is judged over its own window at once;
    * the last input problem (text, level) stands until good data of its kind arrives (or,
      for traffic input and the solver, the next good solve).

    Attributes:
        measured_hz, measured_at_s: the last paired measurement and when it arrived.
        compared_hz: the prediction it is judged against (instant or window mean).
        window: its window's statistics (None for an instantaneous comparison).
        problem, problem_level: the last input problem ("" / OK when none).
    """

    def __init__(self, settings: MonitorSettings, health: HealthMonitor | None = None):
        self.settings = settings
        self.windows = WindowedMeasurements(settings)
        # The alarm side (None: no baseline_file) and the temperatures it needs.
        self.health = health
        self.temperatures = TemperatureHistory(settings.temperature_timeout)
        self.assessment: Assessment | None = None
        self.bare_hz: tuple[float, ...] | None = None
        self.measured_hz: np.ndarray | None = None
        self.measured_at_s = -math.inf
        self.compared_hz: tuple[float, ...] | None = None
        self.window: WindowStats | None = None
        self.matched: list | None = None
        self.waiting: tuple[np.ndarray, float, float] | None = None
        self.problem, self.problem_level = "", Level.OK
        self.problem_source = ""
        # Where and how much: each span's EI change from the judged windows (made at the
        # first window; sensitivities need the bridge only).
        self.spans: SpanTracker | None = None
        # The identified windows judged lately (start ns, end ns, frequencies): a window that
        # comes again (a latched history, a second subscription) is judged once.
        self._judged: deque = deque(maxlen=64)
        # Where each judged window is kept (``io.history.HistoryWriter``; None: nowhere).
        self.history = None

    def age_s(self, now_s: float) -> float:
        """Age of the last paired measurement (s; inf before the first)."""
        return now_s - self.measured_at_s

    def waits_for(self, layout_s: float) -> bool:
        """Whether a measurement waits for the solve of the layout stamped ``layout_s``."""
        return self.waiting is not None and self.waiting[2] == layout_s

    def _pair(self, f, now_s: float, compared, window, matched=None) -> None:
        self.measured_hz, self.measured_at_s = f, now_s
        self.compared_hz, self.window = tuple(compared), window
        self.matched = matched
        self.waiting = None
        if window is None or self.bare_hz is None:
            return
        statuses = self._statuses()
        comp = np.array([m.compensated_hz for m in statuses])
        temperature = self.temperatures.window(window.start_s, window.end_s)
        if self.health is not None:
            self.assessment = self.health.assess(window.end_s, comp, temperature)
        if self.spans is None:
            self.spans = SpanTracker(self.settings.bridge, self.settings.modes)
        a, h = self.assessment, self.health
        judged = h is not None and h.baseline is not None and a is not None and \
            a.end_s == window.end_s and a.state == "MONITORING"
        self.spans.window(window.start_s, window.end_s, comp, self.bare_hz,
                          h.baseline if judged else None, a.expected_hz if judged else None)
        if self.history is not None:
            # The evidence kept (io.history): a store that fails is reported, and keeps what
            # it could not write for the next window; the monitoring goes on.
            problem = self.history.write(
                window.start_s, window.end_s,
                temperature.mean_c if temperature is not None else math.nan,
                [m.measured_hz for m in statuses], list(self.compared_hz), list(self.bare_hz),
                list(comp), a if a is not None and a.end_s == window.end_s else None,
                self.spans.last if self.spans.last is not None and
                self.spans.last.end_s == window.end_s else None)
            if problem:
                self.report("WARN", problem, "history")
            else:
                self.good("history")

    def resume(self, table) -> int:
        """Take up the evidence a window history kept (``io.history.HistoryTable``, read
        back at start): its windows, in time order, feed the span locator as they did when
        judged — against the baseline where the window was judged in MONITORING (its
        expectation then: compensated − residual; the current baseline's covariance), else
        against the bare model — so a restart continues the per-span estimate instead of
        starting it again. A window judged again later (a recording replayed over the same
        time) is not counted twice: the locator skips windows before its last. Returns the
        windows the locator holds."""
        n = len(table.end_s)
        if n == 0 or table.bare_hz is None:
            return 0
        if self.spans is None:
            self.spans = SpanTracker(self.settings.bridge, self.settings.modes)
        baseline = self.health.baseline if self.health is not None else None
        m = self.settings.modes

        def row(a: np.ndarray, i: int) -> np.ndarray:
            out = np.full(m, np.nan)
            k = min(m, a.shape[1])
            out[:k] = a[i, :k]
            return out

        for i in range(n):
            comp = row(table.frequency_hz, i)
            judged = baseline is not None and i < len(table.state) and \
                table.state[i] == "MONITORING"
            self.spans.window(float(table.start_s[i]), float(table.end_s[i]), comp,
                              row(table.bare_hz, i), baseline if judged else None,
                              comp - row(table.residual_hz, i) if judged else None)
        return self.spans.locator.windows if self.spans.locator is not None else 0

    @property
    def span_estimate(self) -> SpanEstimate | None:
        """The latest per-span estimate (None before the first judged window)."""
        return self.spans.last if self.spans is not None else None

    def _statuses(self) -> list:
        s = self.settings
        return compare(self.compared_hz, self.bare_hz, self.measured_hz, 0.0,
                       warn_percent=s.warn, error_percent=s.error, timeout_s=math.inf,
                       matched=self.matched)

    def compensated(self) -> np.ndarray:
        """The last paired measurement's traffic-compensated frequency per bare mode (Hz:
        measured × bare ÷ compared; NaN where no mode matched or it was traffic-split)."""
        return np.array([m.compensated_hz for m in self._statuses()])

    def temperature(self, stamp_s: float, value_c: float, sensor: str = "") -> None:
        """A temperature reading (stamp s, °C); BridgeModalError (nothing kept) if it is not
        finite, implausible or out of order."""
        self.temperatures.add(stamp_s, value_c, sensor)

    def plain(self, f: np.ndarray, now_s: float, layout_s: float | None,
              prediction: "Prediction | None", solve_pending: bool) -> bool:
        """A plain measured array arrived at ``now_s``; whether the comparison changed now."""
        if self.windows.plain_is_windowed(now_s):
            stats = None if layout_s is None else self.windows.plain(layout_s, now_s)
            if stats is not None:
                self._pair(f, now_s, stats.mean_hz, stats)
            return stats is not None
        self.waiting = (f, now_s, -math.inf if layout_s is None else layout_s)
        # Nothing pending: the newest layout is the one last solved (or left unchanged), so
        # the current prediction is the one of this moment.
        return not solve_pending and self.solved_covers(prediction, self.waiting[2])

    def solved_covers(self, prediction: "Prediction | None",
                      layout_s: float | None = None) -> bool:
        """Pair the waiting measurement with ``prediction`` if that covers its layout (the
        prediction's own, or ``layout_s`` when a newer layout left it unchanged); whether it
        did."""
        stamp = prediction.stamp_s if prediction is not None and layout_s is None else layout_s
        if self.waiting is None or prediction is None or stamp < self.waiting[2]:
            return False
        f, at, _ = self.waiting
        self._pair(f, at, prediction.predicted_hz, None)
        return True

    def solved(self, prediction: "Prediction") -> bool:
        """A new prediction: into the window history; pairs a waiting measurement it covers."""
        self.windows.predicted(prediction.stamp_s, prediction.predicted_hz)
        self.bare_hz = tuple(prediction.bare_hz)
        if self.problem_source in ("", "positions", "parameters", "solve"):
            self.problem, self.problem_level, self.problem_source = "", Level.OK, ""
        return self.solved_covers(prediction)

    def stamped(self, f: np.ndarray, start_s: float, end_s: float, now_s: float,
                modes: Sequence = (), positions_m: Sequence[float] = (),
                shapes_at=None, weights=None) -> bool:
        """An identified window [start_s, end_s] arrived; whether a prediction covers it.
        With the modes' shapes at ``positions_m`` and ``shapes_at`` (positions → predicted deck
        shapes, (sensors, modes)), each mode's counterpart is chosen by the model
        (``oma.tracking.match_modes``), else by the nearest frequency."""
        stats = self.windows.stamped(start_s, end_s, now_s, weights)
        if stats is not None:
            matched = None
            if modes and len(positions_m) >= 2 and shapes_at is not None:
                matched = match_modes(modes, stats.mean_hz, shapes_at(positions_m))
            self._pair(f, now_s, stats.mean_hz, stats, matched)
        return stats is not None

    def identified(self, statuses: Sequence, now_s: float, shapes_at=None) -> bool | None:
        """An identifier's ``modal/identified_modes`` message (its statuses) arrived at
        ``now_s``: judged over its window (see :meth:`stamped`); whether a prediction covers
        it, or None when this window was judged already (it came again: ignored). Raises
        BridgeModalError, changing nothing, if the message is malformed."""
        win = parse_identified(statuses)
        f = validate_measured(win.frequencies_hz)
        key = (win.start_ns, win.end_ns, tuple(float(x) for x in f))
        if key in self._judged:
            return None                # the same window again (heard on two subscriptions)
        self._judged.append(key)
        return self.stamped(f, win.start_ns * 1e-9, win.end_ns * 1e-9, now_s, win.modes,
                            win.positions_m, shapes_at, win.weights)

    def report(self, level: str, text: str, source: str = "") -> None:
        """An input problem (WARN or ERROR) from ``source`` ("positions", "parameters",
        "measured", "identified", "temperature", "solve"). It stands until good data of the
        same source arrives (:meth:`good`), or — for the traffic inputs and the solver — the
        next good solve."""
        self.problem, self.problem_level, self.problem_source = text, Level[level], source

    def good(self, source: str) -> None:
        """Good data from ``source`` arrived: its standing problem, if any, is cleared."""
        if self.problem and self.problem_source == source:
            self.problem, self.problem_level, self.problem_source = "", Level.OK, ""

    def with_settings(self, settings: MonitorSettings) -> "MeasurementState":
        """The same state under new parameters (history and last measurement kept)."""
        health = self.health
        if health is not None and settings.health.baseline_file:
            health = health.with_settings(settings.health)
        new = MeasurementState(settings, health if settings.health.baseline_file else None)
        new.windows.history = self.windows.history
        new.temperatures = self.temperatures.with_timeout(settings.temperature_timeout)
        new.assessment, new.bare_hz = self.assessment, self.bare_hz
        new.measured_hz, new.measured_at_s = self.measured_hz, self.measured_at_s
        new.compared_hz, new.window, new.waiting = self.compared_hz, self.window, self.waiting
        new.matched = self.matched
        new._judged = self._judged
        new.history = self.history
        new.problem, new.problem_level = self.problem, self.problem_level
        new.problem_source = self.problem_source
        if self.spans is not None and self.spans.bridge == settings.bridge and \
                self.spans.modes == settings.modes:
            new.spans = self.spans          # the same bridge: the evidence stands
        return new


@dataclass(frozen=True)
class ModeStatus:
    """One predicted mode compared with the measurements.

    Attributes:
        index: 1-based number of the bare bridge mode.
        predicted_hz, bare_hz: predicted loaded (now) and bare-bridge frequency (Hz).
        traffic_shift_percent: (predicted − bare)/bare × 100 (the paper's VIINF for mode 1).
        measured_hz: matched measured frequency (NaN if none matched or stale).
        deviation_percent: (measured − compared)/compared × 100 (NaN if none).
        compensated_hz: measured × bare ÷ compared, the figure to trend for damage (NaN).
        level: "OK", "WARN", "ERROR" or "STALE".
        compared_hz: the prediction the measurement was compared with: the one current when
            it arrived (Hz; equals ``predicted_hz`` unless the layout changed since).
        note: "split" when several identified modes carry this mode's shape (traffic split
            it into coupled modes): its counterpart is ambiguous, so it is not graded (STALE).
        reason: why a mode is STALE (no recent measurement, not identified in the window, or
            its counterpart ambiguous), or why a deviation beyond the error level is only a
            WARN; "" otherwise.
    """

    index: int
    predicted_hz: float
    bare_hz: float
    traffic_shift_percent: float
    measured_hz: float
    deviation_percent: float
    compensated_hz: float
    level: str
    compared_hz: float = math.nan
    note: str = ""
    reason: str = ""


#: A measured frequency is a mode's counterpart only within this of its prediction (%), the
#: same band as the model-guided match (``oma.tracking.match_modes``, 5 %).
MATCH_PERCENT = 5.0
#: An ERROR needs the deviation to exceed this many of the identification's standard
#: deviations too (when the identifier gave one): a short window's scatter is not a change.
ERROR_SIGMAS = 3.0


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
            timeout_s: float, match_percent: float = MATCH_PERCENT,
            compared_hz: Sequence[float] | None = None,
            matched: Sequence | None = None) -> list[ModeStatus]:
    """Grade each predicted mode against the nearest measured frequency.

    A measurement is compared with ``compared_hz``, the prediction that was current when it
    arrived (default: ``predicted_hz``): traffic can move a frequency by per cents within a
    second, so a measurement must not be judged against a later layout. A measured frequency
    matches a mode when it lies within ``match_percent`` of it (each used once, nearest first).
    Level by |deviation|: ERROR ≥ error, WARN ≥ warn, else OK; with a model-guided match
    whose frequency has a standard deviation σ, an ERROR also needs |measured − compared| ≥
    :data:`ERROR_SIGMAS` σ (else WARN, the reason saying so). STALE, with the reason in
    ``reason``, when the last measurement is older than ``timeout_s`` (or none arrived), when
    the mode was not identified in it (nothing within ``match_percent``), or when its
    counterpart is ambiguous. ``matched``: per mode, the model-guided match of an identified
    window (``oma.tracking.Match``: by frequency band and deck shape) replaces the
    nearest-frequency rule; a split match (several identified modes carry the mode's shape) is
    ambiguous and not graded.
    """
    out = []
    fresh = measured_hz is not None and measured_age_s <= timeout_s
    used: set[int] = set()
    compared = list(predicted_hz if compared_hz is None else compared_hz)
    for i, (p, b) in enumerate(zip(predicted_hz, bare_hz), 1):
        c = compared[i - 1] if i <= len(compared) else math.nan
        m = dev = comp = math.nan
        level = "STALE"
        note = ""
        reason = "no recent measurement" if not fresh else ""
        if fresh and matched is not None and math.isfinite(c):
            mt = matched[i - 1] if i <= len(matched) else None
            if mt is not None and mt.split:
                note = "split"
                reason = ("ambiguous: several identified modes carry its shape (traffic split "
                          "it into coupled modes)")
            elif mt is not None and mt.index >= 0:
                m = float(mt.frequency_hz)
                dev = (m - c) / c * 100.0
                comp = traffic_compensated(m, b, c)
                level = ("ERROR" if abs(dev) >= error_percent else
                         "WARN" if abs(dev) >= warn_percent else "OK")
                sd = getattr(mt, "std_hz", math.nan)
                if level == "ERROR" and math.isfinite(sd) and \
                        abs(m - c) < ERROR_SIGMAS * sd:
                    level = "WARN"
                    reason = (f"beyond the error level but within {ERROR_SIGMAS:g} standard "
                              f"deviations ({sd:.3g} Hz) of the identification")
            else:
                reason = (f"not identified in the window (no mode within {match_percent:g} % "
                          f"with its shape)")
        elif fresh and measured_hz.size and math.isfinite(c):
            d = np.abs(measured_hz - c) / c * 100.0
            for j in np.argsort(d):
                if int(j) not in used and d[j] <= match_percent:
                    used.add(int(j))
                    m = float(measured_hz[j])
                    break
            if math.isnan(m):
                reason = f"not identified (no measured frequency within {match_percent:g} %)"
            else:
                dev = (m - c) / c * 100.0
                comp = traffic_compensated(m, b, c)
                level = ("ERROR" if abs(dev) >= error_percent else
                         "WARN" if abs(dev) >= warn_percent else "OK")
        elif fresh and not math.isfinite(c):
            reason = "no prediction to compare with"
        elif fresh:
            reason = "not identified (the measurement holds no frequencies)"
        out.append(ModeStatus(i, float(p), float(b), viinf_percent(p, b), m, dev, comp, level,
                              float(c), note, reason))
    return out


_MODE_MESSAGES = {"OK": "measured matches prediction", "WARN": "deviation above warning level",
                  "ERROR": "deviation above error level", "STALE": "no recent measurement"}


NS = 1_000_000_000


def stamp_ns(sec: int, nanosec: int) -> int:
    """A ROS time (``sec``, ``nanosec``) as integer nanoseconds, exactly."""
    return int(sec) * NS + int(nanosec)


def stamp_text(ns: int) -> str:
    """Integer nanoseconds as exact decimal seconds (``"1765000000.123456789"``): what a
    status reports, so that a stamp read back is the stamp sent."""
    sign, ns = ("-", -ns) if ns < 0 else ("", ns)
    return f"{sign}{ns // NS}.{ns % NS:09d}"


def _fmt(v: float) -> str:
    return "" if math.isnan(v) else f"{v:.10g}"


def baseline_judgement(health: HealthMonitor, assessment: Assessment | None, k: int
                       ) -> tuple[str, str]:
    """Mode ``k``'s (0-based) level against the baseline in ``assessment``, and what it means:
    STALE while training or when the mode, window or temperature was not assessed."""
    a = assessment
    level = a.mode_levels[k] if a is not None and k < len(a.mode_levels) else "STALE"
    if health.baseline is None:
        return level, "TRAINING: no baseline yet"
    if a is not None and k + 1 in a.lost:
        return level, ("ALARM: lost — not identified for longer than a healthy bridge misses "
                       "it, while other modes were")
    if a is None or k >= len(a.mode_levels) or not math.isfinite(a.z[k]):
        return level, "not assessed against the baseline (no window, mode or temperature)"
    return level, {"OK": "within its baseline limit",
                   "WARN": "beyond its baseline limit in this window",
                   "ERROR": "ALARM: beyond its baseline limit, persistently"}[level]


def diagnostics_report(prefix: str, prediction: Prediction | None, settings: MonitorSettings,
                       measured_hz: np.ndarray | None, measured_age_s: float, *,
                       compared_hz: Sequence[float] | None = None,
                       problem: str = "", problem_level: int = 0,
                       solve_time: bool = True, window: WindowStats | None = None,
                       matched: Sequence | None = None, health: HealthMonitor | None = None,
                       assessment: Assessment | None = None,
                       defaulted: Sequence[str] = (),
                       spans: SpanTracker | None = None,
                       hardware_id: str = "") -> list[dict]:
    """The content of the monitor's ``/diagnostics`` array, free of ROS: one solver status and
    one status per predicted mode (the measurement judged against ``compared_hz``, the
    prediction current when it arrived; see :func:`compare`), each a dict with the fields of
    ``diagnostic_msgs/DiagnosticStatus`` (``level`` a :class:`~bridge_modal.levels.Level`,
    ``values`` a list of ``{"key", "value"}``). ``solve_time=False`` leaves the (wall-clock) solve time out, so
    that replays are byte-for-byte repeatable. ``window``: the measurement's window, whose
    statistics are reported per mode (``compared_hz`` is then its mean). ``health``: the alarm
    side (a ``<prefix>: health`` status, and each mode's level from the baseline's per-mode
    limit in ``assessment`` instead of the fixed percentages: TRAINING — STALE — until a
    baseline exists). ``defaulted``: vehicles modelled as the default class (no parameters
    came for them). ``spans``: the per-span locator, whose ``<prefix>: spans`` status comes
    last once it has judged a window. Names are ``<prefix>: task`` as diagnostic_updater
    writes them (``prefix``: the node's name); ``hardware_id`` is the bridge's id (empty: the
    prefix)."""
    r = prediction.result if prediction else None
    level = problem_level if problem else (
        Level.OK if r is None or r.count_verified else Level.WARN)
    message = problem or ("waiting for traffic" if r is None else
                          "solved" if r.count_verified else "not proved complete")
    solve_ms = f"{prediction.solve_time_s * 1e3:.3f}" if prediction and solve_time else ""
    values = [("layout_stamp_s", stamp_text(prediction.stamp_ns) if prediction else ""),
              ("vehicles_on_deck", str(len(r.vehicles_on_deck)) if r else "0"),
              ("vehicles_left_out", ",".join(r.vehicles_left_out) if r else ""),
              ("solve_time_ms", solve_ms),
              ("count_verified", str(r.count_verified).lower() if r else ""),
              ("vehicles_default_class", ",".join(sorted(
                  v for v in defaulted if r and v in r.vehicles_on_deck))),
              ("last_problem", problem)]
    if window is not None:
        values += [("measurement_window_start_s", f"{window.start_s:.9f}"),
                   ("measurement_window_end_s", f"{window.end_s:.9f}"),
                   ("measurement_window_layouts", str(window.layouts)),
                   ("measurement_window_coverage", f"{window.coverage:.4f}"),
                   ("measurement_window_weighting", window.weighting)]
    hw = hardware_id or prefix
    out = [{"level": level, "name": f"{prefix}: solver", "message": message,
            "hardware_id": hw, "values": [{"key": k, "value": v} for k, v in values]}]
    if health is not None:
        out.append(health.status(prefix, assessment, hw))
    if prediction is None:
        return out
    for st in compare(prediction.predicted_hz, prediction.bare_hz, measured_hz, measured_age_s,
                      warn_percent=settings.warn, error_percent=settings.error,
                      timeout_s=settings.timeout, compared_hz=compared_hz, matched=matched):
        text = st.reason or _MODE_MESSAGES[st.level]
        values = [("predicted_hz", st.predicted_hz), ("bare_hz", st.bare_hz),
                  ("measured_hz", st.measured_hz), ("deviation_percent", st.deviation_percent),
                  ("traffic_shift_percent", st.traffic_shift_percent),
                  ("compensated_hz", st.compensated_hz), ("compared_hz", st.compared_hz)]
        if window is not None and st.index <= len(window.mean_hz):
            k = st.index - 1
            values += [("window_mean_hz", window.mean_hz[k]), ("window_min_hz", window.min_hz[k]),
                       ("window_max_hz", window.max_hz[k]), ("window_std_hz", window.std_hz[k])]
        level = st.level
        if health is not None:
            k = st.index - 1
            a = assessment
            level, text = baseline_judgement(health, a, k)
            if a is not None and k < len(a.mode_levels):
                values += [("baseline_hz", a.expected_hz[k]), ("residual_hz", a.residual_hz[k]),
                           ("z", a.z[k]), ("z_limit", a.z_limit)]
        out.append({"level": Level[level], "name": f"{prefix}: mode {st.index}",
                    "message": text, "hardware_id": hw,
                    "values": [{"key": k, "value": _fmt(v)} for k, v in values]})
    if spans is not None and (spans.last is not None or spans.problem):
        out.append(spans.status(prefix, hw))
    return out
