"""The content of the monitor's /diagnostics: solver status and one status per mode."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from bridge_modal.levels import Level
from bridge_modal.monitoring.compare import _MODE_MESSAGES, compare
from bridge_modal.monitoring.health import Assessment, HealthMonitor
from bridge_modal.monitoring.locator import SpanTracker
from bridge_modal.monitoring.predictor import Prediction
from bridge_modal.monitoring.settings import MonitorSettings
from bridge_modal.monitoring.windows import WindowStats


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
                      warn_percent=settings.warn_deviation_percent,
                      error_percent=settings.error_deviation_percent,
                      timeout_s=settings.measurement_timeout_s, compared_hz=compared_hz,
                      matched=matched):
        text = st.reason or _MODE_MESSAGES[st.level]
        nums: list[tuple[str, float]] = [
            ("predicted_hz", st.predicted_hz), ("bare_hz", st.bare_hz),
            ("measured_hz", st.measured_hz), ("deviation_percent", st.deviation_percent),
            ("traffic_shift_percent", st.traffic_shift_percent),
            ("compensated_hz", st.compensated_hz), ("compared_hz", st.compared_hz)]
        if window is not None and st.index <= len(window.mean_hz):
            k = st.index - 1
            nums += [("window_mean_hz", window.mean_hz[k]), ("window_min_hz", window.min_hz[k]),
                     ("window_max_hz", window.max_hz[k]), ("window_std_hz", window.std_hz[k])]
        mode_level = st.level
        if health is not None:
            k = st.index - 1
            a = assessment
            mode_level, text = baseline_judgement(health, a, k)
            if a is not None and k < len(a.mode_levels):
                nums += [("baseline_hz", a.expected_hz[k]), ("residual_hz", a.residual_hz[k]),
                         ("z", a.z[k]), ("z_limit", a.z_limit)]
        out.append({"level": Level[mode_level], "name": f"{prefix}: mode {st.index}",
                    "message": text, "hardware_id": hw,
                    "values": [{"key": key, "value": _fmt(v)} for key, v in nums]})
    if spans is not None and (spans.last is not None or spans.problem):
        out.append(spans.status(prefix, hw))
    return out
