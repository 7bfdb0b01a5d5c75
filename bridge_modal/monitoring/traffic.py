"""What the traffic system has told the monitor: vehicle parameters per id and the
latest layout, turned into a scenario; whether a layout really changed."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from bridge_modal.core.model import VEHICLE_PARAMETER_KEYS, Bridge, Scenario, Vehicle
from bridge_modal.errors import BridgeModalError
from bridge_modal.io.plausible import check_vehicle


#: At most this many vehicles in one layout message (a traffic system gone wrong).
MAX_VEHICLES = 1000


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
