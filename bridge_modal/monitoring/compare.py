"""Each predicted mode graded against the measured frequencies."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from bridge_modal.core.indices import traffic_compensated, viinf_percent
from bridge_modal.errors import BridgeModalError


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


def compare(predicted_hz: Sequence[float], bare_hz: Sequence[float],
            measured_hz: np.ndarray | None,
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
    measured = np.zeros(0) if measured_hz is None else measured_hz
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
        elif fresh and measured.size and math.isfinite(c):
            d = np.abs(measured - c) / c * 100.0
            for j in np.argsort(d):
                if int(j) not in used and d[j] <= match_percent:
                    used.add(int(j))
                    m = float(measured[j])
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
