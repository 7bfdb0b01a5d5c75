"""The identifier's logic, free of ROS: its settings, the model's guide, one window in and the
``modal/identified_modes`` statuses out.

One piece of code for the ``modal_identifier`` node and the offline ``bridge-modal monitor``:
both assemble windows in stamp time (:class:`~bridge_modal.oma.windowing.WindowAssembler`)
and hand each to :meth:`WindowIdentifier.identify`, so a recording judged offline gives what
the nodes would have said.

With a bridge (``bridge.spans``, ``bridge.flexural_rigidity``, ``bridge.mass_per_length``, as
the monitor takes them), the bare bridge is solved once and its first ``modes`` frequencies and
deck shapes at the sensor positions guide the identification (:class:`bridge_modal.oma.Guide`:
band, block rows and orders from the model; a weakly excited pole accepted when it matches a
predicted mode in frequency and shape). Traffic moves a frequency by a few per cent, within
the guide's 8 % tolerance, so the bare model suffices; the monitor then grades each mode
against the loaded prediction of the window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from bridge_modal.core.model import Bridge, Scenario
from bridge_modal.core.results import deflections_at
from bridge_modal.errors import BridgeModalError
from bridge_modal.interface import IDENTIFIER_PARAMETERS
from bridge_modal.io.identified import EMPTY_DECK, identified_statuses
from bridge_modal.io.plausible import check_bridge
from bridge_modal.monitoring.settings import FrozenAfterInit
from bridge_modal.oma import Guide, IdentifiedMode, excitation_profile, identify
from bridge_modal.oma.excitation import BLOCK_S as EXCITATION_BLOCK_S
from bridge_modal.oma.quiet import quiet_samples, runs
from bridge_modal.oma.windowing import Window, WindowAssembler
from bridge_modal.solver import solve

#: The identifier's parameters: name → (default, description). ``None``: not set (no model).
#: Each parameter's (default, description), from the interface table.
PARAMETERS: dict[str, tuple[object, str]] = {p.name: (p.default, p.text)
                                             for p in IDENTIFIER_PARAMETERS}
#: Parameters fixed once the node runs.
READ_ONLY = tuple(p.name for p in IDENTIFIER_PARAMETERS if p.read_only)


class IdentifierSettings(FrozenAfterInit):
    """Validated identifier parameters (BridgeModalError naming the parameter and value).
    Frozen: new values make new settings. Each attribute named like a parameter holds it, as
    resolved (``f_max_hz`` 0 becomes 0.4 × the sample rate); ``bridge`` is built from the
    three bridge parameters (None without them); ``values`` are the parameters as given."""

    def __init__(self, values: Mapping[str, object]):
        unknown = sorted(set(values) - set(PARAMETERS))
        if unknown:
            raise BridgeModalError(f"{unknown[0]}: unknown identifier parameter")
        # Checked one by one below.
        v: dict[str, Any] = {k: d for k, (d, _) in PARAMETERS.items()}
        v.update(values)
        #: The parameters as given (with the defaults filled in).
        self.values: dict[str, object] = dict(v)
        bid = v.get("bridge_id") or ""
        if not isinstance(bid, str) or len(bid) > 200 or not bid.isprintable():
            raise BridgeModalError(f"bridge_id: expected printable text of at most 200 "
                                   f"characters, got {bid!r}")
        self.bridge_id = bid
        self.sensors = list(v["sensors"])
        if not self.sensors or len(set(self.sensors)) != len(self.sensors) or not all(
                isinstance(s, str) and s and all(c.isalnum() or c == "_" for c in s)
                for s in self.sensors):
            raise BridgeModalError(f"sensors: expected distinct names of letters, digits and _, "
                                   f"got {self.sensors!r}")
        try:
            self.sensor_positions_m = [float(x) for x in v["sensor_positions_m"]]
        except (TypeError, ValueError):
            raise BridgeModalError(f"sensor_positions_m: expected numbers, got "
                                   f"{v['sensor_positions_m']!r}") from None
        if len(self.sensor_positions_m) != len(self.sensors):
            raise BridgeModalError(f"sensor_positions_m: expected {len(self.sensors)} values "
                                   f"(one per sensor), got {len(self.sensor_positions_m)}")

        def num(name: str, lo: float, hi: float, lo_open: bool = True) -> float:
            x = v[name]
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) \
                    or (x <= lo if lo_open else x < lo) or x > hi:
                raise BridgeModalError(f"{name}: must lie in {'(' if lo_open else '['}{lo:g}, "
                                       f"{hi:g}], got {x!r}")
            return float(x)

        self.sample_rate_hz = num("sample_rate_hz", 0.0, 1e5)
        self.window_s = num("window_s", 0.0, 86400.0)
        self.window_overlap = num("window_overlap", 0.0, 0.95, lo_open=False)
        self.f_min_hz = num("f_min_hz", 0.0, 0.5 * self.sample_rate_hz)
        f_max = num("f_max_hz", 0.0, 0.5 * self.sample_rate_hz, lo_open=False)
        self.f_max_hz = f_max if f_max > 0 else 0.4 * self.sample_rate_hz
        if self.f_min_hz >= self.f_max_hz:
            raise BridgeModalError(f"f_min_hz: must be below f_max_hz {self.f_max_hz:g}, got "
                                   f"{self.f_min_hz:g}")
        if self.window_s * self.sample_rate_hz < 200:
            raise BridgeModalError(f"window_s: {self.window_s:g} s holds fewer than 200 samples "
                                   f"at {self.sample_rate_hz:g} Hz")
        self.max_order = v["max_order"]
        if isinstance(self.max_order, bool) or not isinstance(self.max_order, int) or \
                not 2 <= self.max_order <= 400:
            raise BridgeModalError(f"max_order: must be an integer in 2…400, got "
                                   f"{v['max_order']!r}")
        self.silence_timeout_s = num("silence_timeout_s", 0.0, 86400.0)
        if not isinstance(v["traffic_aware"], bool):
            raise BridgeModalError(f"traffic_aware: expected true or false, got "
                                   f"{v['traffic_aware']!r}")
        self.traffic_aware = v["traffic_aware"]
        self.vehicle_length_m = num("vehicle_length_m", 0.0, 100.0)
        self.bridge = _model_bridge(v, self.sensors, self.sensor_positions_m)
        self.modes = v["modes"]
        if isinstance(self.modes, bool) or not isinstance(self.modes, int) or \
                not 1 <= self.modes <= 100:
            raise BridgeModalError(f"modes: must be an integer in 1…100, got {v['modes']!r}")
        self._freeze()

    def assembler(self) -> WindowAssembler:
        """A window assembler with these settings (windows laid in stamp time)."""
        return WindowAssembler(self.sensors, self.sample_rate_hz, self.window_s,
                               self.window_s * (1 - self.window_overlap), silence_s=self.silence_timeout_s)


def _model_bridge(v: Mapping[str, Any], sensors: Sequence[str], positions_m: Sequence[float]
                  ) -> Bridge | None:
    """The identifier's bridge model from its three bridge parameters (None when none is
    given), with every sensor on its deck."""
    keys = ("bridge.spans", "bridge.flexural_rigidity", "bridge.mass_per_length")
    given = [k for k in keys if v[k] is not None and len(v[k])]
    if not given:
        return None
    if len(given) < 3:
        missing = [k for k in keys if k not in given][0]
        raise BridgeModalError(f"{missing}: not set (the model needs all three bridge "
                               f"parameters)")
    bridge = check_bridge(Bridge(
        spans=tuple(float(x) for x in v["bridge.spans"]),
        flexural_rigidity=tuple(float(x) for x in v["bridge.flexural_rigidity"]),
        mass_per_length=tuple(float(x) for x in v["bridge.mass_per_length"])))
    deck = sum(bridge.spans)
    for name, x in zip(sensors, positions_m):
        if not 0.0 <= x <= deck:
            raise BridgeModalError(f"sensor_positions_m: {name} at {x:g} m is off the "
                                   f"deck (0…{deck:g} m)")
    return bridge


@dataclass(frozen=True)
class WindowResult:
    """One identified window: its modes, the ``modal/identified_modes`` statuses (dicts
    with the fields of ``diagnostic_msgs/DiagnosticStatus``), and which samples were
    identified (``segments``, in words; "" when the traffic was not used)."""

    window: Window
    modes: tuple[IdentifiedMode, ...]
    statuses: list[dict]
    segments: str = ""


class BareModel:
    """The bare bridge's first ``modes`` modes, solved once: their frequencies and the guide
    they give an identification at any set of sensor positions."""

    #: Deck points for the bare shapes (exact shapes, sampled finely enough that linear
    #: interpolation between them errs by < 0.1 % of a mode's peak for the first ~10 modes).
    SAMPLES = 801

    def __init__(self, bridge: Bridge, modes: int):
        self._modes = solve(Scenario(bridge), modes=modes, n_samples=self.SAMPLES).modes
        self.bare_hz = tuple(float(m.frequency_hz) for m in self._modes)

    def guide(self, positions_m: Sequence[float]) -> Guide:
        """The guide at sensors standing at ``positions_m`` (m from the left abutment): the
        bare frequencies, and their deck shapes when there are two sensors or more (one
        sensor gives no shape)."""
        shapes = deflections_at(self._modes, positions_m) if len(positions_m) >= 2 else None
        return Guide(self.bare_hz, shapes)


def bridge_values(bridge: Bridge, modes: int) -> dict[str, object]:
    """The identifier's model parameters (``bridge.*``, ``modes``) for ``bridge``."""
    return {"bridge.spans": list(bridge.spans),
            "bridge.flexural_rigidity": list(bridge.flexural_rigidity),
            "bridge.mass_per_length": list(bridge.mass_per_length), "modes": modes}


class WindowIdentifier:
    """Identify windows with the settings' options and, when the settings hold a bridge, the
    bare model's guide (solved once, here)."""

    def __init__(self, settings: IdentifierSettings):
        self.settings = settings
        self.model = (BareModel(settings.bridge, settings.modes)
                      if settings.bridge is not None else None)

    def identify(self, w: Window, prefix: str, occupied: np.ndarray | None = None
                 ) -> WindowResult:
        """Identify window ``w`` and give its statuses under ``prefix`` (the node's name).
        ``occupied``: per sample of the window, whether a vehicle was on the deck (from the
        traffic; None: not known). When the deck was empty long enough (``quiet_enough``),
        only those samples are identified — the bare bridge, free of the traffic's blur
        (``oma/quiet.py``), at their true times (the runs never joined end to end) — and the
        excitation weights are zero wherever a vehicle was on, so
        that the monitor's window prediction is the bare bridge's too. Raises
        BridgeModalError (or numpy/scipy's errors on a degenerate window)."""
        s = self.settings
        pos = dict(zip(s.sensors, s.sensor_positions_m))
        positions = [pos[n] for n in w.sensors]
        segments, keep = "", None
        if occupied is not None:
            keep = quiet_samples(occupied, s.sample_rate_hz)
            quiet_s, window_s = keep.sum() / s.sample_rate_hz, w.acc.shape[0] / s.sample_rate_hz
            if quiet_s >= quiet_enough_s(window_s):
                segments = (f"{EMPTY_DECK}: {quiet_s:.0f} s of {window_s:.0f} s in "
                            f"{runs(keep)} segment(s)")
            else:
                segments = (f"whole window (the deck was empty {quiet_s:.0f} s of "
                            f"{window_s:.0f} s: too little alone)")
                keep = None
        modes = identify(w.acc, s.sample_rate_hz, use=keep, f_min_hz=s.f_min_hz, f_max_hz=s.f_max_hz,
                         max_order=s.max_order,
                         guide=self.model.guide(positions) if self.model else None)
        # How hard the deck rang, second by second: the monitor weights its prediction by it
        # (see oma/excitation.py). Identified from the empty deck alone, only the seconds
        # wholly empty weigh.
        profile = excitation_profile(w.acc, s.sample_rate_hz, f_min_hz=s.f_min_hz, f_max_hz=s.f_max_hz)
        if keep is not None:
            profile = empty_deck_profile(profile, keep, s.sample_rate_hz)
        statuses = identified_statuses(prefix, w.start_ns, w.end_ns, modes, w.sensors, s.sample_rate_hz,
                                       w.problems, positions, profile, EXCITATION_BLOCK_S,
                                       segments)
        return WindowResult(w, tuple(modes), statuses, segments)


def empty_deck_profile(profile: np.ndarray, keep: np.ndarray, sample_rate_hz: float
                       ) -> np.ndarray:
    """The excitation ``profile`` (per block of ``oma.excitation.BLOCK_S``) with every block
    not wholly in the kept samples ``keep`` (per sample) set to zero: identified from the empty
    deck alone, the window's prediction is weighted by those seconds only."""
    n = max(1, int(round(EXCITATION_BLOCK_S * sample_rate_hz)))
    starts = np.arange(0, keep.size, n)
    whole = np.minimum.reduceat(np.asarray(keep).astype(np.int8), starts).astype(bool)
    return np.where(whole, profile, 0.0)


def quiet_enough_s(window_s: float) -> float:
    """Empty-deck time a window needs to be identified from it alone (s): a fifth of the
    window, and at least 30 s (SSI needs many periods of the lowest mode) — or the whole of
    most (95 %) of a shorter window."""
    return min(0.95 * float(window_s), max(30.0, 0.2 * window_s))


class DeckOccupancy:
    """When a vehicle was on the deck, from the traffic layouts (stamp time, ns): between
    two layouts the deck counts as occupied if it was at either (a vehicle entering between
    them is on at the second). Layouts older than ``keep_s`` are forgotten."""

    def __init__(self, keep_s: float = 7200.0):
        from collections import deque
        self._t: deque = deque()
        self._on: deque = deque()
        self._keep_ns = int(keep_s * 1e9)

    def add(self, stamp_ns: int, occupied: bool) -> None:
        """One layout: at ``stamp_ns``, whether any vehicle was on the deck."""
        if self._t and stamp_ns < self._t[-1]:
            return                      # out of order: the timeline stays monotonic
        self._t.append(int(stamp_ns))
        self._on.append(bool(occupied))
        while len(self._t) > 2 and self._t[1] < stamp_ns - self._keep_ns:
            self._t.popleft()
            self._on.popleft()

    def mask(self, start_ns: int, sample_rate_hz: float, n: int) -> np.ndarray | None:
        """Per sample of a window starting at ``start_ns`` with ``n`` samples, whether the
        deck was occupied; None when no layout came before the window began, or none after
        it ended (not known)."""
        if not self._t:
            return None
        t = np.asarray(self._t, np.int64)
        on = np.asarray(self._on, bool)
        ts = start_ns + np.round(np.arange(n) * (1e9 / sample_rate_hz)).astype(np.int64)
        if t[0] > ts[0] or t[-1] < ts[-1]:
            return None
        i = np.searchsorted(t, ts, side="right") - 1
        nxt = np.minimum(i + 1, t.size - 1)
        return on[i] | on[nxt]
