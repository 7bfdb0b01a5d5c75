"""Baseline files: the baseline as JSON, and the training windows as they come.

* ``<baseline>`` — JSON: ``{"format": "bridge_modal.baseline", "version": 1, "baseline":
  {...}}`` (``monitoring.baseline.Baseline.to_dict``). Written under a temporary name, flushed
  and renamed into place, so a crash leaves the old file or the new one, never half of one. A
  file already there — valid or corrupt — is never overwritten: it is first renamed aside,
  unchanged, to ``<stem>.replaced-<UTC time>.json``.
* ``<baseline>.training.jsonl`` — one line per training window (end stamp s, frequencies Hz,
  temperature °C), appended and flushed as each window is judged, so a node restarted during
  training resumes with what it had. When training stops the file is renamed to
  ``<baseline>.training-<UTC time>.jsonl`` and kept: the baseline can always be refitted.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from bridge_modal.errors import BridgeModalError
from bridge_modal.monitoring.baseline import Baseline, baseline_from_dict

FORMAT = "bridge_modal.baseline"
VERSION = 1
#: A baseline file bigger than this is not a baseline (refused before reading).
MAX_BYTES = 64 * 1024 * 1024


def _stamp() -> str:
    # The store is IO, not the core: naming a file after the wall clock is what a user expects.
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())


def _aside(path: Path, kind: str) -> Path:
    base = path.with_name(f"{path.stem}.{kind}-{_stamp()}{path.suffix}")
    target, i = base, 1
    while target.exists():
        target = base.with_name(f"{base.stem}-{i}{base.suffix}")
        i += 1
    return target


def load_baseline(path: str | os.PathLike) -> Baseline:
    """The baseline at ``path``; BridgeModalError naming the file and what is wrong (missing,
    unreadable, not JSON, another format or version, malformed)."""
    p = Path(path)
    try:
        if p.exists() and not p.is_file():
            # A device or a pipe reports size 0 and never ends (/dev/zero): refused unread.
            raise BridgeModalError(f"baseline {str(p)!r}: not a regular file")
        size = p.stat().st_size
        if size > MAX_BYTES:
            raise BridgeModalError(f"baseline {str(p)!r}: {size} bytes is too big for a baseline")
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BridgeModalError(f"baseline {str(p)!r}: no such file") from None
    except UnicodeDecodeError:
        raise BridgeModalError(f"baseline {str(p)!r}: not UTF-8 text (corrupt?)") from None
    except OSError as exc:
        raise BridgeModalError(f"baseline {str(p)!r}: cannot read ({exc.strerror})") from None
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise BridgeModalError(f"baseline {str(p)!r}: not valid JSON (corrupt?): "
                               f"{str(exc)[:80]}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise BridgeModalError(f"baseline {str(p)!r}: not a bridge_modal baseline (format "
                               f"{doc.get('format') if isinstance(doc, dict) else None!r})")
    if doc.get("version") != VERSION:
        raise BridgeModalError(f"baseline {str(p)!r}: version {doc.get('version')!r}; this "
                               f"bridge_modal reads version {VERSION}")
    return baseline_from_dict(doc.get("baseline"), f"baseline {str(p)!r}")


def write_baseline(path: str | os.PathLike, baseline: Baseline) -> Path:
    """Write ``baseline`` to ``path`` (see the module doc: an existing file is renamed aside,
    never overwritten); the path written. OSError propagates (the caller reports it)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    doc = {"format": FORMAT, "version": VERSION, "baseline": baseline.to_dict()}
    tmp = p.with_name(f".{p.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "x", encoding="utf-8") as fh:
            json.dump(doc, fh, indent=1, allow_nan=False)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        if p.exists() or p.is_symlink():
            os.rename(p, _aside(p, "replaced"))
        os.rename(tmp, p)
    finally:
        if tmp.exists():
            tmp.unlink()
    return p


class BaselineStore:
    """The node's baseline file and its training log (see the module doc)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.training_path = self.path.with_name(self.path.name + ".training.jsonl")

    def exists(self) -> bool:
        """Whether a file (valid or not) is at the baseline's path."""
        return self.path.exists() or self.path.is_symlink()

    def load(self) -> Baseline:
        """The stored baseline (BridgeModalError: see :func:`load_baseline`)."""
        return load_baseline(self.path)

    def training_windows(self) -> list[tuple[float, tuple[float, ...], float]] | None:
        """The windows of an unfinished training (None when there is none). Unreadable lines
        (a crash in mid-write) are skipped."""
        if not self.training_path.exists():
            return None
        rows = []
        with open(self.training_path, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                try:
                    d = json.loads(line)
                    rows.append((float(d["t_s"]), tuple(math.nan if v is None else float(v)
                                                        for v in d["frequency_hz"]),
                                 math.nan if d["temperature_c"] is None else
                                 float(d["temperature_c"])))
                except (ValueError, KeyError, TypeError):
                    continue
        return rows

    def append_training(self, end_s: float, frequency_hz: ArrayLike,
                        temperature_c: float) -> None:
        """Append one training window and flush it to disk (OSError propagates)."""
        def num(v):
            return None if not math.isfinite(v) else float(v)
        line = json.dumps({"t_s": float(end_s),
                           "frequency_hz": [num(v) for v in np.ravel(frequency_hz)],
                           "temperature_c": num(float(temperature_c))})
        self.training_path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.training_path, "a", encoding="utf-8") as fh:
            fh.write(line + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def save_baseline(self, baseline: Baseline) -> str:
        """Write the baseline and retire the training log (kept under a dated name); the
        baseline's path."""
        written = write_baseline(self.path, baseline)
        if self.training_path.exists():
            os.rename(self.training_path, _aside(self.training_path, "done"))
        return str(written)


    def retire_training(self) -> None:
        """Set an unfinished training's log aside (a known intervention starts a new one):
        renamed to a dated name, never deleted."""
        if self.training_path.exists():
            os.rename(self.training_path, _aside(self.training_path, "set-aside"))


class ReadOnlyStore(BaselineStore):
    """A baseline read, never written (the offline replay): no training log, no saving."""

    def retire_training(self) -> None:
        return None

    def training_windows(self) -> None:
        return None

    def append_training(self, end_s, frequency_hz, temperature_c) -> None:
        raise BridgeModalError("read-only baseline store")

    def save_baseline(self, baseline: Baseline) -> str:
        raise BridgeModalError("read-only baseline store")
