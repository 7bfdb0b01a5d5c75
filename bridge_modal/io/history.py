"""The window history: every judged window kept on disk for months, one SQLite file per bridge.

Per identified window the monitor stores what it saw and concluded — per mode the identified,
predicted (window mean), bare and traffic-compensated frequency, the residual against the
baseline and its z; the window's temperature and level; per span the EI change, its σ and z —
so that a baseline can be fitted or checked, and the trend drawn, from months of evidence that
survive restarts (``bridge-modal baseline fit HISTORY.sqlite``, ``bridge-modal history``).

The file is written the way evidence must be: one transaction per window (a crash leaves the
file as it was before that window, never half a window), rows only ever added — never updated
or deleted — and a window heard twice stored once (its stamps are the key). It is opened only
if it is this format for this bridge: a foreign or corrupt file is one error line and is left
byte for byte as it was (it is first opened read-only to check). stdlib ``sqlite3`` only.
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from bridge_modal.errors import BridgeModalError

FORMAT = "bridge_modal.history"
VERSION = 1
_MAGIC = b"SQLite format 3\x00"

_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE windows (
    id INTEGER PRIMARY KEY,
    start_ns INTEGER NOT NULL, end_ns INTEGER NOT NULL,
    temperature_c REAL, level TEXT NOT NULL, state TEXT NOT NULL,
    UNIQUE (start_ns, end_ns));
CREATE TABLE modes (
    window_id INTEGER NOT NULL REFERENCES windows(id), mode INTEGER NOT NULL,
    identified_hz REAL, predicted_hz REAL, bare_hz REAL, compensated_hz REAL,
    residual_hz REAL, z REAL, level TEXT NOT NULL,
    PRIMARY KEY (window_id, mode));
CREATE TABLE spans (
    window_id INTEGER NOT NULL REFERENCES windows(id), span INTEGER NOT NULL,
    ei_change_percent REAL, std_percent REAL, z REAL, attribution TEXT NOT NULL,
    PRIMARY KEY (window_id, span));
"""
#: The identified shapes of the bare modes' counterparts at the sensors (empty-deck windows
#: only). Created with the first shape stored: a history written before shapes were kept
#: gains the table then, its rows untouched, and reads as one without shapes until then.
_SHAPES = """
CREATE TABLE IF NOT EXISTS shapes (
    window_id INTEGER NOT NULL REFERENCES windows(id), mode INTEGER NOT NULL,
    sensor INTEGER NOT NULL, position_m REAL NOT NULL, value REAL NOT NULL,
    PRIMARY KEY (window_id, mode, sensor));
"""


@dataclass(frozen=True)
class WindowRecord:
    """One judged window, as the history keeps it (NaN: not known).

    Attributes:
        start_ns, end_ns: the window (stamp time, ns).
        temperature_c: its mean deck temperature (°C).
        level, state: the health level ("OK", "WARN", "ERROR", "STALE") and state
            (NO_BASELINE, TRAINING, MONITORING); "STALE"/"" without a baseline_file.
        identified_hz, predicted_hz, bare_hz, compensated_hz: per bare mode 1…m (Hz).
        residual_hz, z: per bare mode, against the baseline (Hz, σ).
        mode_levels: per bare mode.
        span_change_percent, span_std_percent, span_z: per span, the locator's estimate.
        attribution: the locator's ("none", "span", "pattern"; "" before any).
        shapes: per bare mode its identified counterpart's shape at the sensors (NaN where
            none), or () when the window brought no shapes.
        positions_m: the sensors' positions (m), with ``shapes``.
    """

    start_ns: int
    end_ns: int
    temperature_c: float
    level: str
    state: str
    identified_hz: tuple[float, ...]
    predicted_hz: tuple[float, ...]
    bare_hz: tuple[float, ...]
    compensated_hz: tuple[float, ...]
    residual_hz: tuple[float, ...]
    z: tuple[float, ...]
    mode_levels: tuple[str, ...]
    span_change_percent: tuple[float, ...] = ()
    span_std_percent: tuple[float, ...] = ()
    span_z: tuple[float, ...] = ()
    attribution: str = ""
    shapes: tuple[tuple[float, ...], ...] = ()
    positions_m: tuple[float, ...] = ()


def _num(v: float) -> float | None:
    return None if v is None or not math.isfinite(float(v)) else float(v)


def fingerprint(bridge) -> str:
    """The bridge a history belongs to, as stored (spans, EI, m)."""
    return json.dumps({"spans": [float(x) for x in bridge.spans],
                       "flexural_rigidity": [float(x) for x in bridge.flexural_rigidity],
                       "mass_per_length": [float(x) for x in bridge.mass_per_length]},
                      sort_keys=True)


def _check(path: Path, bridge_print: str | None) -> None:
    """BridgeModalError (the file untouched) unless ``path`` is a history of this bridge."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(_MAGIC))
    except OSError as exc:
        raise BridgeModalError(f"history {str(path)!r}: cannot be read ({exc.strerror})") \
            from None
    if head != _MAGIC:
        raise BridgeModalError(f"history {str(path)!r}: not a bridge_modal window history "
                               "(not an SQLite file); left as it is")
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            meta = dict(con.execute("SELECT key, value FROM meta").fetchall())
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise BridgeModalError(f"history {str(path)!r}: not a bridge_modal window history "
                               f"({exc}); left as it is") from None
    if meta.get("format") != FORMAT:
        raise BridgeModalError(f"history {str(path)!r}: another format "
                               f"({meta.get('format')!r}); left as it is")
    if meta.get("version") != str(VERSION):
        raise BridgeModalError(f"history {str(path)!r}: version {meta.get('version')!r}, this "
                               f"program reads {VERSION}; left as it is")
    if bridge_print is not None and meta.get("bridge") != bridge_print:
        raise BridgeModalError(f"history {str(path)!r}: for another bridge ({meta.get('bridge')} "
                               f"against this bridge's {bridge_print}); left as it is")


class WindowHistory:
    """The history file of one bridge, opened for appending (see the module doc)."""

    def __init__(self, path: str | os.PathLike, bridge):
        self.path = Path(path)
        self._print = fingerprint(bridge)
        if self.path.exists() or self.path.is_symlink():
            if not self.path.is_file():
                raise BridgeModalError(f"history {str(self.path)!r}: not a regular file; "
                                       "left as it is")
            _check(self.path, self._print)
            self._con = sqlite3.connect(self.path, isolation_level=None)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # Created under a temporary name and renamed: a file at the path is always a
            # whole, valid history.
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
            con = sqlite3.connect(tmp, isolation_level=None)
            try:
                con.executescript("BEGIN;" + _SCHEMA + "COMMIT;")
                con.executemany("INSERT INTO meta VALUES (?, ?)", [
                    ("format", FORMAT), ("version", str(VERSION)), ("bridge", self._print)])
            finally:
                con.close()
            try:
                os.link(tmp, self.path)           # never over a file created meanwhile
            except FileExistsError:
                os.unlink(tmp)
                _check(self.path, self._print)
            else:
                os.unlink(tmp)
            self._con = sqlite3.connect(self.path, isolation_level=None)
        self._con.execute("PRAGMA synchronous=FULL")

    def append(self, r: WindowRecord) -> bool:
        """Store one window in one transaction; False when it is there already (same
        stamps). sqlite3.Error / OSError propagate (the caller keeps the record)."""
        con = self._con
        con.execute("BEGIN IMMEDIATE")
        try:
            cur = con.execute(
                "INSERT OR IGNORE INTO windows (start_ns, end_ns, temperature_c, level, state) "
                "VALUES (?, ?, ?, ?, ?)", (int(r.start_ns), int(r.end_ns),
                                           _num(r.temperature_c), r.level, r.state))
            if cur.rowcount == 0:
                con.execute("ROLLBACK")
                return False
            wid = cur.lastrowid
            con.executemany(
                "INSERT INTO modes VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [(wid, k + 1, _num(r.identified_hz[k]), _num(r.predicted_hz[k]),
                  _num(r.bare_hz[k]), _num(r.compensated_hz[k]), _num(r.residual_hz[k]),
                  _num(r.z[k]), r.mode_levels[k]) for k in range(len(r.bare_hz))])
            con.executemany(
                "INSERT INTO spans VALUES (?, ?, ?, ?, ?, ?)",
                [(wid, s, _num(r.span_change_percent[s]), _num(r.span_std_percent[s]),
                  _num(r.span_z[s]), r.attribution)
                 for s in range(len(r.span_change_percent))])
            rows = [(wid, k + 1, j, float(x), float(v)) for k, sh in enumerate(r.shapes)
                    for j, (x, v) in enumerate(zip(r.positions_m, sh)) if math.isfinite(v)]
            if rows:
                con.execute(_SHAPES)
                con.executemany("INSERT INTO shapes VALUES (?, ?, ?, ?, ?)", rows)
            con.execute("COMMIT")
        except BaseException:
            con.execute("ROLLBACK")
            raise
        return True

    def close(self) -> None:
        """Close the file (every stored window is on disk already)."""
        self._con.close()


@dataclass(frozen=True)
class HistoryTable:
    """A history read back, windows in time order.

    Attributes:
        start_s, end_s: the windows (s), (n,).
        temperature_c, level: per window.
        frequency_hz: per window and mode, the traffic-compensated frequency (Hz; NaN), (n, m).
        residual_hz, z: per window and mode against the baseline of the time (NaN), (n, m).
        span_change_percent, span_std_percent: per window and span (NaN), (n, spans).
        bridge: the fingerprint (dict).
        state: per window, the health state it was judged in ("MONITORING", …; "" without
            a baseline).
        bare_hz: per window and mode, the bare model's frequency (Hz; NaN), (n, m).
        shapes: per window, its shapes at the sensors, (sensors, m) with NaN where a mode had
            none, or None (no shapes kept).
        shape_positions_m: per window, the sensors' positions (m; () without shapes).
    """

    start_s: np.ndarray
    end_s: np.ndarray
    temperature_c: np.ndarray
    level: tuple[str, ...]
    frequency_hz: np.ndarray
    residual_hz: np.ndarray
    z: np.ndarray
    span_change_percent: np.ndarray
    span_std_percent: np.ndarray
    bridge: dict
    state: tuple[str, ...] = ()
    bare_hz: np.ndarray | None = None
    shapes: tuple[np.ndarray | None, ...] = ()
    shape_positions_m: tuple[tuple[float, ...], ...] = ()


def is_history(path: str | os.PathLike) -> bool:
    """Whether ``path`` starts as an SQLite file does (a history, or another SQLite file)."""
    try:
        with open(path, "rb") as fh:
            return fh.read(len(_MAGIC)) == _MAGIC
    except OSError:
        return False


def read_history(path: str | os.PathLike) -> HistoryTable:
    """Every window of a history file, opened read-only (BridgeModalError, one line, for a
    missing, foreign or corrupt file — left as it is)."""
    p = Path(path)
    if not p.is_file():
        raise BridgeModalError(f"history {str(p)!r}: no such file")
    _check(p, None)
    con = sqlite3.connect(f"file:{p}?mode=ro", uri=True)
    try:
        bridge = json.loads(dict(con.execute("SELECT key, value FROM meta"))["bridge"])
        wins = con.execute("SELECT id, start_ns, end_ns, temperature_c, level, state "
                           "FROM windows ORDER BY end_ns, start_ns").fetchall()
        modes = con.execute("SELECT window_id, mode, compensated_hz, residual_hz, z, bare_hz "
                            "FROM modes").fetchall()
        spans = con.execute("SELECT window_id, span, ei_change_percent, std_percent "
                            "FROM spans").fetchall()
        kept = con.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND "
                           "name = 'shapes'").fetchone()
        shape_rows = con.execute("SELECT window_id, mode, sensor, position_m, value "
                                 "FROM shapes").fetchall() if kept else []
    except (sqlite3.Error, KeyError, ValueError) as exc:
        raise BridgeModalError(f"history {str(p)!r}: unreadable ({exc}); left as it is") \
            from None
    finally:
        con.close()
    row = {w[0]: i for i, w in enumerate(wins)}
    n = len(wins)
    m = max((r[1] for r in modes), default=0)
    s = max((r[1] + 1 for r in spans), default=0)
    F, R, Z, B = (np.full((n, m), np.nan) for _ in range(4))
    S, SD = np.full((n, s), np.nan), np.full((n, s), np.nan)
    nan = lambda v: math.nan if v is None else v  # noqa: E731
    for wid, k, f, r, z, b in modes:
        i = row[wid]
        F[i, k - 1], R[i, k - 1], Z[i, k - 1], B[i, k - 1] = nan(f), nan(r), nan(z), nan(b)
    for wid, j, c, sd in spans:
        S[row[wid], j], SD[row[wid], j] = nan(c), nan(sd)
    shapes, positions = _shapes_of(shape_rows, row, n, m)
    return HistoryTable(np.array([w[1] * 1e-9 for w in wins]),
                        np.array([w[2] * 1e-9 for w in wins]),
                        np.array([nan(w[3]) for w in wins], float),
                        tuple(w[4] for w in wins), F, R, Z, S, SD, bridge,
                        tuple(w[5] for w in wins), B, shapes, positions)


def _shapes_of(rows, row: dict, n: int, m: int
               ) -> tuple[tuple[np.ndarray | None, ...], tuple[tuple[float, ...], ...]]:
    """Per window, its shapes (sensors, m) and the sensors' positions from the ``shapes``
    rows (window_id, mode, sensor, position_m, value)."""
    by: dict[int, dict[int, float]] = {}
    vals: dict[int, list] = {}
    for wid, k, j, x, v in rows:
        by.setdefault(row[wid], {})[j] = x
        vals.setdefault(row[wid], []).append((k, j, v))
    shapes: list[np.ndarray | None] = [None] * n
    positions: list[tuple[float, ...]] = [()] * n
    for i, pos in by.items():
        c = max(pos) + 1
        positions[i] = tuple(pos.get(j, math.nan) for j in range(c))
        a = np.full((c, m), np.nan)
        for k, j, v in vals[i]:
            if 1 <= k <= m:
                a[j, k - 1] = v
        shapes[i] = a
    return tuple(shapes), tuple(positions)


def record_of(start_s: float, end_s: float, temperature_c: float, identified: Sequence[float],
              predicted: Sequence[float], bare: Sequence[float], compensated: Sequence[float],
              assessment=None, estimate=None, shapes=None,
              positions_m: Sequence[float] = ()) -> WindowRecord:
    """A :class:`WindowRecord` from the monitor's window (s, °C, Hz per bare mode), its
    health assessment (``monitoring.health.Assessment`` or None), span estimate
    (``monitoring.locator.SpanEstimate`` or None) and the bare modes' shapes at sensors at
    ``positions_m`` (m), (sensors, modes), or None."""
    m = len(bare)
    nan = (math.nan,) * m
    a = assessment
    e = estimate
    return WindowRecord(
        int(round(start_s * 1e9)), int(round(end_s * 1e9)), float(temperature_c),
        a.level if a is not None else "STALE", a.state if a is not None else "",
        tuple(float(x) for x in identified), tuple(float(x) for x in predicted),
        tuple(float(x) for x in bare), tuple(float(x) for x in compensated),
        tuple(a.residual_hz[:m]) if a is not None else nan,
        tuple(a.z[:m]) if a is not None else nan,
        tuple(a.mode_levels[:m]) if a is not None else ("STALE",) * m,
        tuple(e.change_percent) if e is not None else (),
        tuple(e.std_percent) if e is not None else (),
        tuple(e.z) if e is not None else (), e.attribution if e is not None else "",
        tuple(tuple(float(v) for v in col) for col in np.asarray(shapes, float).T)
        if shapes is not None else (),
        tuple(float(x) for x in positions_m) if shapes is not None else ())


class HistoryWriter:
    """A :class:`WindowHistory` as the monitor's sink (``MeasurementState.history``): each
    window is queued and written; a failing disk keeps the queue (the last
    ``MAX_PENDING``) for the next window and says so."""

    MAX_PENDING = 10_000

    def __init__(self, history: WindowHistory):
        from collections import deque
        self.history = history
        self.pending: deque = deque(maxlen=self.MAX_PENDING)

    def write(self, start_s: float, end_s: float, temperature_c: float,
              identified: Sequence[float], predicted: Sequence[float], bare: Sequence[float],
              compensated: Sequence[float], assessment=None, estimate=None, shapes=None,
              positions_m: Sequence[float] = ()) -> str:
        """Queue and write one window (arguments as :func:`record_of`): "" when everything
        queued is on disk, else the problem (one line)."""
        self.pending.append(record_of(start_s, end_s, temperature_c, identified, predicted,
                                      bare, compensated, assessment, estimate, shapes,
                                      positions_m))
        while self.pending:
            try:
                self.history.append(self.pending[0])
            except (sqlite3.Error, OSError) as exc:
                return (f"window history {str(self.history.path)!r} not written "
                        f"({len(self.pending)} window(s) kept in memory): {exc}")
            self.pending.popleft()
        return ""
