"""From a recording to a verdict: the identifier and the monitor offline, in one deterministic
process (``bridge-modal monitor``).

A recording of accelerations (``sensor_msgs/Imu`` on ``…/sensors/<name>/imu``), traffic
(``traffic/vehicle_positions``, ``traffic/vehicle_parameters``) and, optionally, temperature is
read in log-time order (several bags — a split recording — are merged). The samples are
windowed in stamp time by the identifier's own :class:`~bridge_modal.oma.windowing.
WindowAssembler`; each window is identified by the node's
:class:`~bridge_modal.monitoring.identifier.WindowIdentifier` (model-guided by the monitor's
bridge) and handed, as the ``modal/identified_modes`` message the node would publish, to the
replay's :class:`~bridge_modal.replay.OfflineMonitor` — the monitor node's state machine. No
logic is copied: what the two nodes would say live is what this says, window by window.

The recording's own ``modal/measured_frequencies`` and ``modal/identified_modes`` are skipped
(this run produces its own). Times in the outputs are seconds since the recording's first
message (its log time).
"""

from __future__ import annotations

import heapq
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import SimpleNamespace
from typing import Callable, Iterable, Sequence

import numpy as np

from bridge_modal.interface import DIAGNOSTICS, IDENTIFIED, MEASURED, PREDICTED
from bridge_modal.errors import BridgeModalError
from bridge_modal.io.bag import TOPICS, BagMessage, BagWriter, QoS, imu_sample, read_bag
from bridge_modal.io.recording import IMU, recording_facts, sensor_name
from bridge_modal.monitoring import MonitorSettings
from bridge_modal.monitoring.diagnostics import baseline_judgement
from bridge_modal.monitoring.identifier import (IdentifierSettings, WindowIdentifier,
                                                bridge_values)
from bridge_modal.oma.windowing import NS, Window
from bridge_modal.replay import OfflineMonitor, topic_kind

IDENTIFIER_PREFIX = "/bridge_modal_identifier"
#: The identification window when neither a config nor the recording says otherwise (s).
DEFAULT_WINDOW_S = 600.0
#: A recording shorter than this many default windows gets windows of a third of its length.
_SHORT = 3

WINDOW_FIELDS = ("window_start_s", "window_end_s", "mode", "bare_hz", "predicted_hz",
                 "predicted_min_hz", "predicted_max_hz", "identified_hz", "std_hz",
                 "damping_ratio", "mac", "error_percent", "compensated_hz", "level", "reason",
                 "segments")


@dataclass(frozen=True)
class WindowMode:
    """One bare mode judged over one identification window.

    Attributes:
        window_start_s, window_end_s: the window (s since the recording's first message).
        mode: the bare mode, 1-based.
        bare_hz: its bare-bridge frequency (Hz).
        predicted_hz, predicted_min_hz, predicted_max_hz: the loaded prediction over the
            window: its (excitation-weighted) mean, and the extremes the traffic reached (Hz;
            NaN when no prediction covers the window).
        identified_hz: the identified counterpart (Hz; NaN when the mode was not found).
        std_hz: its standard deviation (Hz; NaN: not estimated, see the identifier's reason).
        damping_ratio: its damping ratio (1; NaN).
        mac: MAC between its shape and the predicted one (1; NaN without shapes).
        error_percent: (identified − predicted)/predicted × 100 (NaN).
        compensated_hz: identified × bare ÷ predicted, the traffic-free figure to trend (Hz).
        level: OK, WARN, ERROR or STALE (with a baseline: its per-mode alarm level).
        reason: why a mode is STALE, or what its level means against a baseline.
        segments: which part of the window was identified ("empty deck: …", "whole
            window …"; "" when the traffic was not used).
    """

    window_start_s: float
    window_end_s: float
    mode: int
    bare_hz: float
    predicted_hz: float
    predicted_min_hz: float
    predicted_max_hz: float
    identified_hz: float
    std_hz: float
    damping_ratio: float
    mac: float
    error_percent: float
    compensated_hz: float
    level: str
    reason: str
    segments: str = ""


@dataclass(frozen=True)
class Event:
    """Something the recording says happened (e.g. a twin bag's damage): [start_s, end_s] in
    s since the first message (end NaN: from then on), and what."""

    start_s: float
    end_s: float
    text: str


@dataclass
class MonitorRun:
    """What ``monitor`` produced.

    Attributes:
        rows: one per window and bare mode, in window order.
        windows: identification windows judged.
        failed: one line per window that could not be identified (its modes STALE).
        skipped: windows the assembler skipped (too few usable sensors), one line each.
        messages: recording messages read.
        skipped_topics: the recording's own identifier outputs left out, by topic.
        problems: input problems the monitor met.
        damaged: corrupted parts of the recording skipped.
        events: what the recording's metadata says happened.
        identifier: the identifier settings used (from a config or from the recording).
        t0_ns: the first message's log time (ns since the epoch).
        assessments: health judgements per window (with a baseline).
        spans: the monitor's per-span estimate after each judged window
            (``monitoring.locator.SpanEstimate``, its ``end_s`` in s since the first message).
        spans_against: what the shifts were measured against (the baseline or the bare model).
        spans_shapes: whether identified shapes joined the frequencies ("at sensors … m"; why
            not; "none yet": no window identified from the empty deck);
            ``spans_shapes_weighed`` whether they hold evidence yet.
        resumed: windows of an existing ``history`` the span locator took up before the
            recording's (0: none).
    """

    rows: list[WindowMode] = field(default_factory=list)
    windows: int = 0
    failed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    messages: int = 0
    skipped_topics: dict[str, int] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    damaged: list[str] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    identifier: IdentifierSettings | None = None
    t0_ns: int = 0
    assessments: list = field(default_factory=list)
    spans: list = field(default_factory=list)
    spans_against: str = "the bare model"
    spans_shapes: str = "none yet"
    spans_shapes_weighed: bool = False
    resumed: int = 0

    def level_counts(self) -> dict[str, int]:
        """How many window-modes reached each level."""
        out = {k: 0 for k in ("OK", "WARN", "ERROR", "STALE")}
        for r in self.rows:
            out[r.level] = out.get(r.level, 0) + 1
        return out


def _rate_from_stamps(paths: Sequence[str | os.PathLike], sensor: str) -> float:
    """The sample rate of ``sensor`` from the median interval of its first stamps (Hz)."""
    t = []
    for m in _merged(paths, None):
        if m.type_name == IMU and sensor_name(m.topic) == sensor:
            s = imu_sample(m.data)
            if s is not None:
                t.append(s[0])
            if len(t) > 200:
                break
    if len(t) < 3:
        raise BridgeModalError(f"sample rate: {sensor!r} has fewer than three samples")
    dt = float(np.median(np.diff(t))) * 1e-9
    if dt <= 0:
        raise BridgeModalError(f"sample rate: {sensor!r}'s stamps do not increase")
    return 1.0 / dt


def identifier_from_recording(paths: Sequence[str | os.PathLike], settings: MonitorSettings, *,
                              positions_m: Sequence[float] | None = None,
                              window_s: float | None = None) -> IdentifierSettings:
    """Identifier settings for a recording that came without an identifier config: its Imu
    sensors (by name), their positions (``positions_m`` in the sensors' name order, else the
    recording's metadata), its sample rate (metadata, else the stamps), windows of
    ``window_s`` (default 600 s, or a third of a recording shorter than 30 min), guided by
    the monitor's bridge. BridgeModalError says what is missing and how to give it."""
    facts = recording_facts(paths)
    sensors = facts["sensors"]
    if not sensors:
        raise BridgeModalError(f"monitor: {str(paths[0])!r}: no sensor_msgs/Imu topics "
                               f"…/sensors/<name>/imu (or no summary: give "
                               f"--identifier-config)")
    if positions_m is not None:
        if len(positions_m) != len(sensors):
            raise BridgeModalError(f"--positions: expected {len(sensors)} values (sensors "
                                   f"{', '.join(sensors)}), got {len(positions_m)}")
        pos = [float(x) for x in positions_m]
    elif facts["positions_m"] and all(s in facts["positions_m"] for s in sensors):
        pos = [float(facts["positions_m"][s]) for s in sensors]
    else:
        raise BridgeModalError(f"--positions: the recording does not say where sensors "
                               f"{', '.join(sensors)} stand; give --positions x1,x2,… (m, in "
                               f"that order) or --identifier-config")
    rate = facts["sample_rate_hz"] or _rate_from_stamps(paths, sensors[0])
    if window_s is None:
        dur = facts["duration_s"]
        window_s = DEFAULT_WINDOW_S if dur is None or dur >= _SHORT * DEFAULT_WINDOW_S \
            else max(dur / _SHORT, 200.0 / rate)
    return IdentifierSettings({
        "sensors": sensors, "sensor_positions_m": pos, "sample_rate_hz": float(rate),
        "window_s": float(window_s), **bridge_values(settings.bridge, settings.modes)})


def with_bridge(ident: IdentifierSettings, settings: MonitorSettings) -> IdentifierSettings:
    """``ident`` guided by the monitor's bridge when it names none itself."""
    if ident.bridge is not None:
        return ident
    return IdentifierSettings({**ident.values, **bridge_values(settings.bridge,
                                                                settings.modes)})


def _merged(paths: Sequence[str | os.PathLike], damaged: list[str] | None
            ) -> Iterable[BagMessage]:
    # Imu channels stay raw (imu_sample reads their bytes); the rest is decoded.
    streams = [read_bag(p, decode=lambda topic, type_name: type_name != IMU, damaged=damaged)
               for p in paths]
    if len(streams) == 1:
        return streams[0]
    return heapq.merge(*streams, key=lambda m: m.log_time_ns)


def _num(v) -> float:
    return float(v) if v is not None else math.nan


def monitor_recording(paths: Sequence[str | os.PathLike], settings: MonitorSettings,
                      identifier: IdentifierSettings, *,
                      outputs: str | os.PathLike | None = None,
                      progress: Callable[[Iterable], Iterable] | None = None,
                      max_solve_rate_hz: float | None = None,
                      history: str | os.PathLike | None = None,
                      traffic_aware: bool = True) -> MonitorRun:
    """Run the identifier and the monitor over the recording ``paths`` (one or more MCAP
    bags, merged by log time); write what the nodes would publish to ``outputs`` (MCAP).
    ``max_solve_rate_hz``: the node's solve-rate cap (``monitoring.SolveSchedule``) on the
    recording's log time (default: the monitor config's ``max_solve_rate_hz``, as the node;
    0: every layout). Two a second moved the window predictions of bag 5 by ≤ 0.13 % and
    those of docs/your-own-bridge.md by ≤ 0.02 % against every layout (10 a second).
    ``history``: also keep every judged window in this SQLite window history (``io.history``;
    appended to when it exists — the same windows are not stored twice). ``traffic_aware``:
    identify each window from the samples when the recording's traffic left the deck empty,
    when there are enough of them (``oma/quiet.py``), else from the whole window."""
    if max_solve_rate_hz is None:
        max_solve_rate_hz = settings.max_solve_rate_hz
    if not paths:
        raise BridgeModalError("monitor: no bag given")
    identifier = with_bridge(identifier, settings)
    run = MonitorRun(identifier=identifier)
    facts = recording_facts(paths)
    writer = _outputs_writer(outputs, paths)
    monitor = OfflineMonitor(settings, writer, max_solve_rate_hz=max_solve_rate_hz)
    if history:
        from bridge_modal.io.history import HistoryWriter, WindowHistory, read_history
        try:
            monitor.meas.history = HistoryWriter(WindowHistory(history, settings.bridge))
            # The evidence kept so far: the locator continues from it (checked above as
            # this bridge's history).
            run.resumed = monitor.meas.resume(read_history(history))
        except BaseException:
            if writer is not None:
                writer.close()
            raise
    ident = WindowIdentifier(identifier)
    asm = identifier.assembler()
    try:
        _feed(paths, run, monitor, ident, asm, writer, settings.modes, traffic_aware, progress)
    finally:
        if writer is not None:
            writer.close()
        if monitor.meas.history is not None:
            monitor.meas.history.history.close()
    if run.messages == 0:
        raise BridgeModalError(f"monitor: {str(paths[0])!r} holds no messages")
    run.skipped = list(asm.skipped)
    run.problems = list(monitor.result.problems)
    run.assessments = list(monitor.result.assessments)
    run.events.extend(_damage_events(facts["damage"] or []))
    return run


def _outputs_writer(outputs: str | os.PathLike | None, paths: Sequence[str | os.PathLike]
                    ) -> BagWriter | None:
    """The MCAP of what the nodes would publish (None: not asked for)."""
    if outputs is None:
        return None
    writer = BagWriter(outputs, metadata={"bridge_modal": {
        "monitor_of": ",".join(os.path.basename(str(p)) for p in paths),
        "synthetic": "false"}})
    for topic in (IDENTIFIED, MEASURED, PREDICTED, DIAGNOSTICS):
        type_name, qos = TOPICS[topic]
        writer.add_topic(topic if topic.startswith("/") else "/" + topic, type_name, qos)
    return writer


def _feed(paths, run: MonitorRun, monitor: OfflineMonitor, ident: WindowIdentifier, asm,
          writer: BagWriter | None, modes: int, traffic_aware: bool, progress) -> None:
    """The recordings' messages in log-time order: accelerometer samples into windows (each
    finished window identified and judged), traffic and temperature to the monitor; the
    recording's own measured or identified frequencies are counted and left out."""
    wanted = set(ident.settings.sensors)
    stream = _merged(paths, run.damaged)
    for m in (progress(stream) if progress else stream):
        run.messages += 1
        if run.messages == 1:
            run.t0_ns = m.log_time_ns
        if m.type_name == IMU:
            name = sensor_name(m.topic)
            if name is None or name not in wanted:
                continue
            s = imu_sample(m.data)
            if s is None:
                continue
            asm.add(name, s[0], s[1])
            nxt = asm.next_end_ns
            if nxt is not None and s[0] >= nxt:
                for w in asm.ready():
                    _judge(run, monitor, ident, w, m.log_time_ns, modes, writer, traffic_aware)
            continue
        kind = topic_kind(m.topic, m.type_name)
        if kind in ("measured", "identified"):
            run.skipped_topics[m.topic] = run.skipped_topics.get(m.topic, 0) + 1
            continue
        if kind:
            monitor.feed(m)
    # The recording's end: the last window that every sensor completed is already out.
    monitor.finish()


def _damage_events(damage: Sequence) -> list[Event]:
    """The twin's damage, as the recording's metadata states it, as events (times from the
    run's start, which is the recording's first message)."""
    out = []
    for d in damage:
        try:
            start, end = float(d["start_s"]), _num(d.get("end_s"))
            text = (f"damage: span {int(d['span'])} loses {100 * float(d['loss']):g} % of its "
                    f"EI" if d.get("x0_m") is None else
                    f"damage: span {int(d['span'])} loses {100 * float(d['loss']):g} % of its "
                    f"EI over {float(d['x0_m']):g}…{_num(d.get('x1_m')):g} m")
        except (KeyError, TypeError, ValueError):
            continue
        out.append(Event(start, end, text))
    return out


def _judge(run: MonitorRun, monitor: OfflineMonitor, ident: WindowIdentifier, w: Window,
           now_ns: int, modes: int, writer: BagWriter | None, traffic_aware: bool = True
           ) -> None:
    """Identify window ``w`` and hand it to the monitor as the node's message at ``now_ns``
    (``traffic_aware``: from the empty-deck samples when there are enough, see
    ``WindowIdentifier.identify``)."""
    run.windows += 1
    t0 = run.t0_ns
    ws, we = (w.start_ns - t0) * 1e-9, (w.end_ns - t0) * 1e-9

    def stale(reason: str) -> None:
        bare = monitor.predictor.bare_hz
        for k in range(modes):
            run.rows.append(WindowMode(ws, we, k + 1, bare[k], *(math.nan,) * 9, "STALE",
                                       reason))

    occupied = monitor.occupancy.mask(w.start_ns, ident.settings.sample_rate_hz, w.acc.shape[0]) \
        if traffic_aware and ident.settings.traffic_aware else None
    try:
        result = ident.identify(w, IDENTIFIER_PREFIX, occupied)
    except Exception as exc:  # noqa: BLE001 - one bad window must not end the run
        text = f"window {ws:.1f}…{we:.1f} s not identified: {exc}"
        run.failed.append(text)
        stale(text)
        return
    stamp = {"sec": w.end_ns // NS, "nanosec": w.end_ns % NS}
    if writer is not None:
        writer.write("/" + IDENTIFIED, {"header": {"stamp": stamp, "frame_id": ""},
                                                 "status": result.statuses}, now_ns)
        writer.write("/" + MEASURED,
                     {"layout": {"dim": [], "data_offset": 0},
                      "data": [md.frequency_hz for md in result.modes]}, now_ns)
    rows_before = len(monitor.result.rows)
    msg = SimpleNamespace(status=result.statuses)
    monitor.feed(BagMessage("/" + IDENTIFIED, "diagnostic_msgs/msg/DiagnosticArray",
                            now_ns, now_ns, b"", msg, QoS()))
    monitor.result.messages -= 1          # made here, not read from the recording
    rows = monitor.result.rows
    if len(rows) == rows_before or rows[-1].event != "measurement":
        stale("no prediction covers the window (no traffic layout yet)")
        return
    meas = monitor.meas
    win = meas.window
    segments = result.segments
    a = meas.assessment if meas.health is not None else None
    est = meas.span_estimate
    if est is not None and (not run.spans or run.spans[-1] is not est):
        run.spans.append(replace(est, end_s=est.end_s - t0 * 1e-9))
        run.spans_against = meas.spans.against
        run.spans_shapes = meas.spans.shapes_text
        run.spans_shapes_weighed = meas.spans.shapes_weighed
    for k, st in enumerate(rows[-1].modes[:modes]):
        j = -1
        mac = math.nan
        if meas.matched is not None and k < len(meas.matched) and meas.matched[k].index >= 0:
            j, mac = meas.matched[k].index, meas.matched[k].mac
        elif not math.isnan(st.measured_hz):
            j = min(range(len(result.modes)),
                    key=lambda i: abs(result.modes[i].frequency_hz - st.measured_hz))
        md = result.modes[j] if j >= 0 else None
        level, reason = st.level, st.reason
        if meas.health is not None:
            # The node's own judgement; a mode the window lacks keeps the comparison's reason.
            level, text = baseline_judgement(meas.health, a, k)
            reason = reason if level == "STALE" and reason else text
        run.rows.append(WindowMode(
            ws, we, k + 1, st.bare_hz, st.compared_hz,
            win.min_hz[k] if win is not None and k < len(win.min_hz) else math.nan,
            win.max_hz[k] if win is not None and k < len(win.max_hz) else math.nan,
            st.measured_hz, md.frequency_std_hz if md else math.nan,
            md.damping_ratio if md else math.nan, mac, st.deviation_percent,
            st.compensated_hz, level, reason, segments))


def write_windows_csv(rows: Sequence[WindowMode], path: str | os.PathLike) -> None:
    """``windows.csv``: a header of :data:`WINDOW_FIELDS`, one line per window and mode
    (empty where NaN)."""
    import csv
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(WINDOW_FIELDS)
        for r in rows:
            line = []
            for name in WINDOW_FIELDS:
                v = getattr(r, name)
                if isinstance(v, float):
                    line.append("" if math.isnan(v) else f"{v:.10g}")
                else:
                    line.append(v)
            w.writerow(line)


_COLOURS = {"OK": "tab:green", "WARN": "tab:orange", "ERROR": "tab:red", "STALE": "0.6"}


def plot_run(run: MonitorRun, path: str | os.PathLike, *, title: str = "") -> None:
    """``monitor.png``: a panel per bare mode over bag time — the bare frequency, the band the
    loaded prediction spanned in each window and its mean, the identified frequency (±1 std)
    coloured by level, STALE windows ticked at the bottom — and the recording's events."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    modes = sorted({r.mode for r in run.rows})
    if not modes:
        raise BridgeModalError("monitor: no window to plot (is the recording shorter than one "
                               "identification window?)")
    fig, axes = plt.subplots(len(modes), 1, figsize=(9, 1.9 * len(modes) + 0.8), sharex=True,
                             squeeze=False)
    for ax, k in zip(axes[:, 0], modes):
        rs = [r for r in run.rows if r.mode == k]
        tc = np.array([(r.window_start_s + r.window_end_s) / 2 for r in rs])
        ax.axhline(rs[0].bare_hz, color="k", ls="--", lw=0.8, label="bare")
        lo = np.array([r.predicted_min_hz for r in rs])
        hi = np.array([r.predicted_max_hz for r in rs])
        ax.fill_between(tc, lo, hi, color="tab:blue", alpha=0.2, step="mid",
                        label="predicted (traffic range)")
        ax.plot(tc, [r.predicted_hz for r in rs], color="tab:blue", lw=1, label="predicted")
        for lv in ("OK", "WARN", "ERROR"):
            sel = [r for r in rs if r.level == lv and not math.isnan(r.identified_hz)]
            if sel:
                ax.errorbar([(r.window_start_s + r.window_end_s) / 2 for r in sel],
                            [r.identified_hz for r in sel],
                            yerr=[0 if math.isnan(r.std_hz) else r.std_hz for r in sel],
                            fmt="o", ms=4, color=_COLOURS[lv], label=f"identified {lv}")
        stale = [r for r in rs if r.level == "STALE"]
        if stale:
            y0 = np.nanmin([rs[0].bare_hz] + [v for v in lo if not math.isnan(v)]) * 0.985
            ax.plot([(r.window_start_s + r.window_end_s) / 2 for r in stale],
                    [y0] * len(stale), "|", color=_COLOURS["STALE"], ms=8, label="STALE")
        for ev in run.events:
            end = ev.end_s if math.isfinite(ev.end_s) else ev.start_s
            ax.axvspan(ev.start_s, max(end, ev.start_s + 1e-6), color="tab:red", alpha=0.12)
            ax.axvline(ev.start_s, color="tab:red", lw=0.8)
        ax.set_ylabel(f"mode {k} (Hz)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=3, loc="upper right")
    if run.events:
        axes[0, 0].set_title("; ".join(e.text for e in run.events), fontsize=8, color="tab:red",
                             loc="left")
    axes[-1, 0].set_xlabel("time since the recording's start (s)")
    fig.suptitle(title or "bridge-modal monitor", fontsize=10)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- where and how much: the monitor's per-span estimates, window by window -----------------
SPAN_FIELDS = ("window_end_s", "span", "ei_change_percent", "std_percent", "z", "attribution",
               "named_spans", "one_span_change_percent", "one_span_std_percent",
               "windows_used")


def write_spans_csv(estimates: Sequence, path: str | os.PathLike) -> None:
    """``spans.csv``: :data:`SPAN_FIELDS`, one line per window and span (empty where NaN;
    ``window_end_s`` in s since the recording's start, as in windows.csv)."""
    import csv
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "x", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(SPAN_FIELDS)
        for e in estimates:
            for s, (c, sd, z) in enumerate(zip(e.change_percent, e.std_percent, e.z)):
                w.writerow([f"{e.end_s:.6f}", s] + [_cell(v) for v in (c, sd, z)]
                           + [e.attribution, " ".join(map(str, e.spans)),
                              _cell(e.one_span_percent), _cell(e.one_span_std_percent),
                              e.windows])


def _cell(v: float) -> str:
    return "" if math.isnan(v) else f"{v:.6g}"


def plot_spans(estimates: Sequence, events: Sequence[Event], path: str | os.PathLike, *,
               title: str = "") -> None:
    """``spans.png``: each span's EI change over bag time with its ±2σ band, the recording's
    events marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    if not estimates:
        raise BridgeModalError("monitor: no window to locate")
    n = len(estimates[0].change_percent)
    fig, ax = plt.subplots(figsize=(9, 3.4))
    t = np.array([e.end_s for e in estimates])
    for s in range(n):
        c = np.array([e.change_percent[s] for e in estimates])
        sd = np.array([e.std_percent[s] for e in estimates])
        line, = ax.plot(t, c, lw=1.2, label=f"span {s}")
        ax.fill_between(t, c - 2 * sd, c + 2 * sd, color=line.get_color(), alpha=0.15)
    for ev in events:
        ax.axvline(ev.start_s, color="tab:red", lw=0.8)
    ax.axhline(0.0, color="k", lw=0.6)
    lim = max(2.0, float(np.nanmax(np.abs([e.change_percent for e in estimates]))) * 1.5)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("time since the recording's start (s)")
    ax.set_ylabel("EI change (%), ±2σ")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=min(n, 4), loc="lower left")
    ax.set_title(title + ("\n" + estimates[-1].text if estimates else ""), fontsize=8,
                 loc="left")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
