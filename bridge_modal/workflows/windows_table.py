"""Tables of identified windows for the baseline CLI: CSV files (tracked or in untracked
slots) and bags replayed through the monitor.

* **tracked CSV** — one row per window: ``t_s`` (s) or ``window_start_utc`` / ``time_utc``
  (ISO 8601), optionally ``temperature_c`` (°C), and ``frequency_hz_1``, ``frequency_hz_2``, …
  (Hz, empty where a mode was not found). ``bridge-modal baseline check --csv`` writes it.
* **slot CSV** — the layout of continuous-monitoring databases (``docs/data/mast``):
  ``slotK_frequency_hz`` and optionally ``slotK_mpc`` per window, where slot K is *not* the
  same physical mode from row to row. The modes are tracked across windows
  (:func:`bridge_modal.oma.tracking.track_slots`) to reference frequencies, given or found as
  the peaks of the frequencies' density.
* **temperature CSV** (``--temperature``) — ``window_start_utc`` (or ``t_s``) and one or more
  temperature columns (``temperature_c`` or names ending ``_degC``): their mean per row, joined
  on the time key.
* **bag** — replayed with the monitor's config: each identified window's traffic-compensated
  frequencies and its temperature, as the node would train on them.
"""

from __future__ import annotations

import csv
import math
import os
import re
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from bridge_modal.errors import BridgeModalError
from bridge_modal.oma.tracking import reference_frequencies, track_slots

_TIME_KEYS = ("t_s", "window_start_utc", "time_utc")
_SLOT = re.compile(r"^slot(\d+)_frequency_hz$")
_TRACKED = re.compile(r"^frequency_hz_(\d+)$")


@dataclass(frozen=True)
class WindowTable:
    """Windows, in time order.

    Attributes:
        t_s: window stamps (s; POSIX time for ISO inputs), (n,).
        frequency_hz: per window and mode (NaN: not found), (n, m).
        temperature_c: per window (NaN: none), (n,).
        modes: 1-based mode numbers of the columns.
        references_hz: the reference frequency of each column (slot inputs; else empty).
        source: where it came from (for messages).
        shapes, shape_positions_m: per window (window histories), its identified shapes at
            the sensors, (sensors, m), or None, and the sensors' positions (m); empty when
            no input keeps shapes.
        bridge: the bridge the windows were judged on (a history's spans, EI, m), or None.
    """

    t_s: np.ndarray
    frequency_hz: np.ndarray
    temperature_c: np.ndarray
    modes: tuple[int, ...]
    references_hz: tuple[float, ...] = ()
    source: str = ""
    shapes: tuple[np.ndarray | None, ...] = ()
    shape_positions_m: tuple[tuple[float, ...], ...] = ()
    bridge: dict | None = None

    def between(self, start_s: float = -math.inf, end_s: float = math.inf) -> "WindowTable":
        """The windows with start_s ≤ t < end_s."""
        keep = (self.t_s >= start_s) & (self.t_s < end_s)
        idx = np.flatnonzero(keep)
        return WindowTable(self.t_s[keep], self.frequency_hz[keep], self.temperature_c[keep],
                           self.modes, self.references_hz, self.source,
                           tuple(self.shapes[i] for i in idx) if self.shapes else (),
                           tuple(self.shape_positions_m[i] for i in idx) if self.shapes
                           else (), self.bridge)


def parse_time(text: str, where: str) -> float:
    """Seconds from a number or an ISO 8601 time (POSIX seconds; a trailing Z is UTC, a time
    without a zone is taken as UTC)."""
    text = text.strip()
    try:
        return float(text)
    except ValueError:
        pass
    try:
        dt = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise BridgeModalError(f"{where}: expected seconds or an ISO 8601 time, got "
                               f"{text!r}") from None
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=timezone.utc)
    return dt.timestamp()


def _number(text: str, where: str) -> float:
    if text is None or text.strip() == "" or text.strip().lower() == "nan":
        return math.nan
    try:
        v = float(text)
    except ValueError:
        raise BridgeModalError(f"{where}: expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise BridgeModalError(f"{where}: expected a finite number, got {text!r}")
    return v


def _read_csv(path: str | os.PathLike) -> tuple[list[str], list[dict]]:
    p = Path(path)
    try:
        with open(p, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            rows = list(reader)
            return list(reader.fieldnames or []), rows
    except FileNotFoundError:
        raise BridgeModalError(f"{str(p)!r}: no such file") from None
    except UnicodeDecodeError:
        raise BridgeModalError(f"{str(p)!r}: not UTF-8 text") from None
    except csv.Error as exc:
        raise BridgeModalError(f"{str(p)!r}: not a CSV file ({exc})") from None
    except OSError as exc:
        raise BridgeModalError(f"{str(p)!r}: cannot read ({exc.strerror})") from None


def _time_key(fields: Sequence[str], path) -> str:
    for k in _TIME_KEYS:
        if k in fields:
            return k
    raise BridgeModalError(f"{str(path)!r}: no time column (one of {', '.join(_TIME_KEYS)})")


def load_temperatures(path: str | os.PathLike) -> dict[float, float]:
    """Time key (s) → mean of the row's temperature columns (°C; rows without any skipped)."""
    fields, rows = _read_csv(path)
    key = _time_key(fields, path)
    cols = [f for f in fields if f == "temperature_c" or f.endswith("_degC")]
    if not cols:
        raise BridgeModalError(f"{str(path)!r}: no temperature column (temperature_c or "
                               "*_degC)")
    out = {}
    for i, row in enumerate(rows, 2):
        vals = [_number(row[c], f"{path}: line {i}: {c}") for c in cols]
        vals = [v for v in vals if math.isfinite(v)]
        if vals:
            out[parse_time(row[key], f"{path}: line {i}: {key}")] = sum(vals) / len(vals)
    return out


def load_csv(path: str | os.PathLike, *, temperature_path: str | os.PathLike | None = None,
             references_hz: Sequence[float] | None = None, min_mpc: float = 0.0,
             max_relative: float = 0.03,
             reference_range_s: tuple[float, float] = (-math.inf, math.inf)) -> WindowTable:
    """A :class:`WindowTable` from a tracked or a slot CSV (see the module doc). Slot CSV:
    the modes are tracked to ``references_hz``, or, when none are given, to the modes found in
    the windows stamped within ``reference_range_s`` (s, [start, end)) — the training period,
    so that a damaged stretch later in the file does not move the references; a slot is
    matched to a reference within ``max_relative`` (1)."""
    fields, rows = _read_csv(path)
    if not rows:
        raise BridgeModalError(f"{str(path)!r}: no rows")
    key = _time_key(fields, path)
    t = np.array([parse_time(r[key], f"{path}: line {i}: {key}") for i, r in
                  enumerate(rows, 2)])
    slots = sorted((int(m.group(1)), f) for f in fields if (m := _SLOT.match(f)))
    tracked = sorted((int(m.group(1)), f) for f in fields if (m := _TRACKED.match(f)))
    refs: tuple[float, ...] = ()
    if tracked:
        F = np.array([[_number(r[f], f"{path}: line {i}: {f}") for _, f in tracked]
                      for i, r in enumerate(rows, 2)])
        modes = tuple(k for k, _ in tracked)
    elif slots:
        S = np.array([[_number(r[f], f"{path}: line {i}: {f}") for _, f in slots]
                      for i, r in enumerate(rows, 2)])
        mpc = None
        mpc_cols = [f"slot{k}_mpc" for k, _ in slots]
        if all(c in fields for c in mpc_cols):
            mpc = np.array([[_number(r[c], f"{path}: line {i}: {c}") for c in mpc_cols]
                            for i, r in enumerate(rows, 2)])
        if references_hz:
            refs = tuple(references_hz)
        else:
            lo, hi = reference_range_s
            rows_in = (t >= lo) & (t < hi)
            refs = tuple(reference_frequencies(S[rows_in], None if mpc is None else
                                               mpc[rows_in], min_mpc=min_mpc))
        if not refs:
            raise BridgeModalError(f"{str(path)!r}: no mode is found in enough windows to "
                                   "track (give --modes-near)")
        F = track_slots(S, refs, mpc, min_mpc=min_mpc, max_relative=max_relative)
        modes = tuple(range(1, len(refs) + 1))
    else:
        raise BridgeModalError(f"{str(path)!r}: no frequency columns (frequency_hz_<k> or "
                               "slot<k>_frequency_hz)")
    bad = np.isfinite(F) & (F <= 0)
    if bad.any():
        raise BridgeModalError(f"{str(path)!r}: frequencies must be > 0 Hz, got {F[bad][0]:g}")
    if "temperature_c" in fields and temperature_path is None:
        T = np.array([_number(r["temperature_c"], f"{path}: line {i}: temperature_c")
                      for i, r in enumerate(rows, 2)])
    elif temperature_path is not None:
        temps = load_temperatures(temperature_path)
        T = np.array([temps.get(float(x), math.nan) for x in t])
    else:
        T = np.full(t.size, math.nan)
    order = np.argsort(t, kind="stable")
    return WindowTable(t[order], F[order], T[order], modes, refs, str(path))


def load_bag(path: str | os.PathLike, settings) -> WindowTable:
    """Replay the bag with the monitor's ``settings`` (``MonitorSettings``) and collect what
    the node would train on: per identified window, the traffic-compensated frequency of each
    bare mode (Hz) and the window's temperature (°C)."""
    from dataclasses import replace
    from bridge_modal.io.bag import read_bag
    from bridge_modal.monitoring.health import HealthMonitor
    from bridge_modal.replay import OfflineMonitor

    health = HealthMonitor(replace(settings.health, baseline_file=str(path), training_windows=0))
    health.start_training()
    monitor = OfflineMonitor(settings, health=health)
    for m in read_bag(path):
        monitor.feed(m)
    ts = health.training_set()
    if ts.t_s.size == 0:
        raise BridgeModalError(f"{str(path)!r}: no measurement window was paired with a "
                               "prediction (does the bag hold modal/identified_modes?)")
    return WindowTable(ts.t_s, ts.frequency_hz, ts.temperature_c, ts.modes, (), str(path))


def load_windows(paths: Sequence[str | os.PathLike], settings=None, **csv_options
                 ) -> WindowTable:
    """Every input's windows, joined in time order: tracked or slot CSVs, window histories
    (``io.history``) and bags (which need ``settings``)."""
    tables = []
    from bridge_modal.io.history import is_history, read_history
    for p in paths:
        if is_history(p):
            # A monitor's window history: the traffic-compensated frequencies it judged.
            h = read_history(p)
            n = len(h.end_s)
            tables.append(WindowTable(h.end_s, h.frequency_hz, h.temperature_c,
                                      tuple(range(1, h.frequency_hz.shape[1] + 1)), (),
                                      str(p), tuple(h.shapes) or (None,) * n,
                                      tuple(h.shape_positions_m) or ((),) * n, h.bridge))
        elif str(p).endswith(".mcap"):
            if settings is None:
                raise BridgeModalError(f"{str(p)!r}: a bag needs --config (the monitor's "
                                       "node config)")
            tables.append(load_bag(p, settings))
        else:
            tables.append(load_csv(p, **csv_options))
    m = {t.frequency_hz.shape[1] for t in tables}
    if len(m) != 1:
        raise BridgeModalError(f"inputs: different numbers of modes ({sorted(m)})")
    t = np.concatenate([x.t_s for x in tables])
    order = np.argsort(t, kind="stable")
    shapes: tuple = ()
    positions: tuple = ()
    if any(x.shapes for x in tables):
        # Inputs without shapes (CSV, bags) have none for their windows.
        sh = [v for x in tables for v in (x.shapes or (None,) * x.t_s.size)]
        ps = [v for x in tables for v in (x.shape_positions_m or ((),) * x.t_s.size)]
        shapes, positions = tuple(sh[i] for i in order), tuple(ps[i] for i in order)
    bridges = [x.bridge for x in tables if x.bridge is not None]
    return WindowTable(t[order], np.vstack([x.frequency_hz for x in tables])[order],
                       np.concatenate([x.temperature_c for x in tables])[order],
                       tables[0].modes, tables[0].references_hz,
                       ", ".join(x.source for x in tables), shapes, positions,
                       bridges[0] if bridges else None)


def write_table(path: str | os.PathLike, table: WindowTable,
                extra: Mapping[str, Sequence] | None = None) -> None:
    """Write a tracked CSV (plus ``extra`` columns), refusing an existing file."""
    extra = {} if extra is None else extra
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    try:
        fh = open(p, "x", newline="")
    except FileExistsError:
        raise BridgeModalError(f"{str(p)!r}: exists; not overwritten") from None
    with fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "temperature_c"] + [f"frequency_hz_{k}" for k in table.modes]
                   + list(extra))
        for i in range(table.t_s.size):
            w.writerow([f"{table.t_s[i]:.6f}", _cell(table.temperature_c[i])]
                       + [_cell(v) for v in table.frequency_hz[i]]
                       + [_cell(col[i]) for col in extra.values()])


def _cell(v) -> str:
    """A CSV cell: text as it is, a number to 10 digits, NaN empty."""
    if isinstance(v, str):
        return v
    return f"{float(v):.10g}" if math.isfinite(v) else ""
