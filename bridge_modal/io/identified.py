"""The identifier's stamped output, ``modal/identified_modes`` (diagnostic_msgs/DiagnosticArray),
as plain dicts, and reading it back (the monitor, the replay, reports).

``header.stamp`` is the window's end. Status 0, ``<prefix>: window``, carries the window
(``window_start_ns``, ``window_end_ns``, ``window_s``), the sample rate, the sensors used and
any sensor problems (level WARN naming the sensor). Then one status per identified mode,
``<prefix>: mode k`` (k = 1, 2, … by frequency), with ``frequency_hz``, ``frequency_std_hz``,
``damping_ratio``, ``damping_std``, ``mpc``, ``n_poles``, ``support``, ``shape`` (comma-separated,
at the window's ``sensors``, whose ``sensor_positions_m`` the window status gives) and, when a
model guided the identification, ``bare_mode`` (the bare mode it is the counterpart of,
1-based; empty: none) and ``mac`` (with that mode's predicted shape). An empty
``frequency_std_hz`` comes with ``frequency_std_reason``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

from bridge_modal.errors import BridgeModalError
from bridge_modal.levels import Level


#: How the window status's ``segments`` begins when only empty-deck samples were identified.
EMPTY_DECK = "empty deck"


@dataclass(frozen=True)
class IdentifiedWindow:
    """What one identified window said: its span (ns since the epoch) and mode frequencies."""

    start_ns: int
    end_ns: int
    frequencies_hz: tuple[float, ...]
    frequency_std_hz: tuple[float, ...]
    shapes: tuple[tuple[float, ...], ...] = ()
    positions_m: tuple[float, ...] = ()
    excitation_block_s: float = 0.0
    excitation: tuple[float, ...] = ()
    bare_modes: tuple[int | None, ...] = ()
    macs: tuple[float, ...] = ()
    segments: str = ""

    @property
    def empty_deck(self) -> bool:
        """Whether the window was identified from empty-deck samples alone (its shapes are
        the bare bridge's)."""
        return self.segments.startswith(EMPTY_DECK)

    @property
    def weights(self) -> tuple[float, tuple[float, ...]] | None:
        """(block s, mean squares) of the response over the window, or None if not sent."""
        return (self.excitation_block_s, self.excitation) if self.excitation else None

    @property
    def modes(self) -> list["WindowMode"]:
        """The modes as (frequency_hz, shape) pairs, for ``oma.tracking.match_modes``."""
        return [WindowMode(f, sh, sd) for f, sh, sd in zip(self.frequencies_hz, self.shapes,
                                                            self.frequency_std_hz)]


@dataclass(frozen=True)
class WindowMode:
    """One identified mode of a window: frequency (Hz), shape at the window's sensors, and
    the frequency's standard deviation (Hz; NaN when not estimated)."""

    frequency_hz: float
    shape: tuple[float, ...]
    frequency_std_hz: float = math.nan


def _fmt(v: float) -> str:
    return "" if isinstance(v, float) and math.isnan(v) else f"{v:.10g}"


def identified_statuses(prefix: str, start_ns: int, end_ns: int, modes: Sequence[Any],
                        sensors: Sequence[str], sample_rate_hz: float,
                        problems: Sequence[str] = (),
                        positions_m: Sequence[float] = (),
                        excitation: Iterable[float] = (),
                        excitation_block_s: float = 0.0, segments: str = "") -> list[dict]:
    """Statuses of one window (dicts with the fields of DiagnosticStatus; ``modes`` are
    :class:`~bridge_modal.oma.IdentifiedMode`, their shapes at ``sensors``, which stand at
    ``positions_m``; ``excitation``: the response's mean square per block of
    ``excitation_block_s`` from the window's start, ``oma.excitation_profile``; ``segments``:
    which part of the window was identified, in words)."""
    level = Level.WARN if problems else Level.OK
    text = "; ".join(problems) if problems else f"{len(modes)} mode(s) identified"
    window = [("window_start_ns", str(int(start_ns))), ("window_end_ns", str(int(end_ns))),
              ("window_s", _fmt((end_ns - start_ns) * 1e-9)),
              ("sample_rate_hz", _fmt(sample_rate_hz)), ("sensors", ",".join(sensors)),
              ("sensor_positions_m", ",".join(_fmt(float(x)) for x in positions_m)),
              ("modes", str(len(modes)))]
    if segments:
        window.append(("segments", segments))
    excitation = [float(v) for v in excitation]
    if excitation:
        window += [("excitation_block_s", _fmt(float(excitation_block_s))),
                   ("excitation_ms2", ",".join(f"{float(v):.4g}" for v in excitation))]
    out = [{"level": level, "name": f"{prefix}: window", "message": text, "hardware_id": prefix,
            "values": [{"key": k, "value": v} for k, v in window]}]
    for k, m in enumerate(modes, 1):
        vals = [("frequency_hz", m.frequency_hz), ("frequency_std_hz", m.frequency_std_hz),
                ("damping_ratio", m.damping_ratio), ("damping_std", m.damping_std),
                ("mpc", m.mpc), ("n_poles", float(m.n_poles)),
                ("support", float(getattr(m, "support", math.nan)))]
        values = [{"key": a, "value": _fmt(b)} for a, b in vals]
        reason = getattr(m, "frequency_std_reason", "")
        if reason:
            values.append({"key": "frequency_std_reason", "value": reason})
        bare = getattr(m, "bare_mode", None)
        values += [{"key": "bare_mode", "value": "" if bare is None else str(int(bare))},
                   {"key": "mac", "value": _fmt(float(getattr(m, "mac", math.nan)))}]
        values.append({"key": "shape", "value": ",".join(_fmt(float(v)) for v in m.shape)})
        out.append({"level": Level.OK, "name": f"{prefix}: mode {k}", "message": "identified",
                    "hardware_id": prefix, "values": values})
    return out


def parse_identified(statuses: Sequence[Any]) -> IdentifiedWindow:
    """The window and frequencies of an ``identified_modes`` message's statuses (objects with
    ``name`` and ``values`` of ``key``/``value``, or the dicts above); BridgeModalError if it is
    not one."""
    def values(st) -> dict[str, str]:
        vals = st["values"] if isinstance(st, dict) else st.values
        return {(kv["key"] if isinstance(kv, dict) else kv.key):
                (kv["value"] if isinstance(kv, dict) else kv.value) for kv in vals}

    def name(st) -> str:
        return st["name"] if isinstance(st, dict) else st.name

    if not statuses or not name(statuses[0]).endswith(": window"):
        raise BridgeModalError("identified modes: the first status must be the window")
    w = values(statuses[0])
    try:
        start, end = int(w["window_start_ns"]), int(w["window_end_ns"])
    except (KeyError, ValueError):
        raise BridgeModalError(f"identified modes: window_start_ns/window_end_ns: expected "
                               f"integers, got {w.get('window_start_ns')!r}, "
                               f"{w.get('window_end_ns')!r}") from None
    if end <= start:
        raise BridgeModalError(f"identified modes: window end {end} is not after its start "
                               f"{start}")
    f, sd, shapes, bare, macs = [], [], [], [], []
    for st in statuses[1:]:
        v = values(st)
        b = v.get("bare_mode", "")
        bare.append(int(b) if b.isdigit() and int(b) >= 1 else None)
        try:
            macs.append(float(v["mac"]) if v.get("mac") else math.nan)
        except ValueError:
            macs.append(math.nan)
        try:
            f.append(float(v["frequency_hz"]))
            sd.append(float(v["frequency_std_hz"]) if v.get("frequency_std_hz") else math.nan)
        except (KeyError, ValueError):
            raise BridgeModalError(f"identified modes: {name(st)}: frequency_hz: expected a "
                                   f"number, got {v.get('frequency_hz')!r}") from None
        shapes.append(_floats(v.get("shape", "")))
    positions = _floats(w.get("sensor_positions_m", ""))
    # Shapes are usable only when every mode has one per sensor position.
    if not positions or any(len(sh) != len(positions) for sh in shapes):
        shapes, positions = [], ()
    block, profile = 0.0, _floats(w.get("excitation_ms2", ""))
    try:
        block = float(w.get("excitation_block_s", "0") or 0)
    except ValueError:
        profile = ()
    # A profile is used only when it is well formed: positive blocks, non-negative values,
    # not all zero, and no longer than the window plus one block.
    if not (block > 0 and profile and min(profile) >= 0 and max(profile) > 0 and
            (len(profile) - 1) * block <= (end - start) * 1e-9 + 1e-9):
        block, profile = 0.0, ()
    return IdentifiedWindow(start, end, tuple(f), tuple(sd), tuple(shapes), positions, block,
                            profile, tuple(bare), tuple(macs), w.get("segments", ""))


def _floats(text: str) -> tuple[float, ...]:
    try:
        out = tuple(float(x) for x in text.split(",")) if text else ()
    except ValueError:
        return ()
    return out if all(math.isfinite(x) for x in out) else ()
