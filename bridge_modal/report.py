"""What a monitoring run said, over time: rows of per-mode comparisons, written as CSV, summed
up as a short table, and drawn as predicted and measured frequencies with the deviation band.

Rows come from an offline replay (:mod:`bridge_modal.replay`) or from the ``/diagnostics`` of a
recorded node run (:func:`rows_from_bag`), so both are reported the same way.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from bridge_modal.errors import BridgeModalError
from bridge_modal.levels import Level
from bridge_modal.monitoring import ModeStatus

_LEVEL_NAMES = {int(lv): lv.name for lv in Level}
_FIELDS = ("predicted_hz", "bare_hz", "measured_hz", "deviation_percent",
           "traffic_shift_percent", "compensated_hz", "compared_hz", "level")


@dataclass(frozen=True)
class Row:
    """The monitor's judgement at one instant.

    Attributes:
        t_s: time since the start of the run (s, from message log times).
        event: "solve" (a new layout was solved) or "measurement" (a measurement arrived);
            "diagnostics" for rows read back from a recorded run.
        vehicles_on_deck: vehicles the solve put on the deck.
        modes: one comparison per predicted mode, ascending.
    """

    t_s: float
    event: str
    vehicles_on_deck: int
    modes: tuple[ModeStatus, ...]


def write_csv(rows: Sequence[Row], path: str | os.PathLike) -> None:
    """One line per row: t_s, event, vehicles_on_deck, then per mode i the fields of
    :class:`~bridge_modal.monitoring.ModeStatus` suffixed ``_i`` (empty where NaN)."""
    n = max((len(r.modes) for r in rows), default=0)
    header = ["t_s", "event", "vehicles_on_deck"] + [f"{f}_{i}" for i in range(1, n + 1)
                                                     for f in _FIELDS]
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            line = [f"{r.t_s:.6f}", r.event, r.vehicles_on_deck]
            for m in r.modes:
                line += ["" if math.isnan(v) else f"{v:.10g}" for v in
                         (m.predicted_hz, m.bare_hz, m.measured_hz, m.deviation_percent,
                          m.traffic_shift_percent, m.compensated_hz, m.compared_hz)] + [m.level]
            w.writerow(line)


def rows_from_bag(path: str | os.PathLike, node: str | None = None,
                  damaged: list[str] | None = None) -> list[Row]:
    """Rows from the ``/diagnostics`` a monitor node published, read from a recorded bag.
    ``node``: whose statuses (the monitor's fully qualified name, its statuses' hardware_id);
    by default the only monitor in the bag — a bag holding several (two bridges on one graph,
    recorded by another tool) raises BridgeModalError naming them. ``damaged``: skip the
    corrupted chunks of the bag, each described in this list (see ``io.bag.read_bag``)."""
    from bridge_modal.io.bag import read_bag

    # One pass: rows per monitor (statuses grouped by hardware_id), the choice at the end.
    rows: dict[str, list[Row]] = {}
    t0 = None
    for m in read_bag(path, damaged=damaged):
        t0 = m.log_time_ns if t0 is None else t0
        if not m.topic.endswith("diagnostics") or "DiagnosticArray" not in m.type_name:
            continue
        modes: dict[str, list[ModeStatus]] = {}
        vehicles: dict[str, int] = {}
        for st in m.message.status:
            values = {kv.key: kv.value for kv in st.values}
            if st.name.endswith(": solver"):
                vehicles[st.hardware_id] = int(values.get("vehicles_on_deck") or 0)
            elif ": mode " in st.name:
                def num(key: str) -> float:
                    v = values.get(key, "")
                    return float(v) if v else math.nan
                level = st.level if isinstance(st.level, int) else st.level[0]
                modes.setdefault(st.hardware_id, []).append(ModeStatus(
                    int(st.name.rsplit(" ", 1)[1]), num("predicted_hz"), num("bare_hz"),
                    num("traffic_shift_percent"), num("measured_hz"), num("deviation_percent"),
                    num("compensated_hz"), _LEVEL_NAMES.get(level, "?"), num("compared_hz")))
        for who, ms in modes.items():
            rows.setdefault(who, []).append(Row(
                (m.log_time_ns - t0) * 1e-9, "diagnostics", vehicles.get(who, 0),
                tuple(sorted(ms, key=lambda s: s.index))))
    if not rows:
        raise BridgeModalError(f"report: {str(path)!r} holds no mode statuses on /diagnostics"
                               + (f" that can be read ({damaged[0]})" if damaged else ""))
    if node is None:
        if len(rows) > 1:
            raise BridgeModalError(f"report: {str(path)!r} holds the statuses of several "
                                   f"monitors ({', '.join(sorted(rows))}): give --node")
        (node,) = rows
    if node not in rows:
        raise BridgeModalError(f"report: --node {node!r}: no statuses of it in {str(path)!r} "
                               f"(monitors: {', '.join(sorted(rows))})")
    return rows[node]


def summary_table(rows: Sequence[Row], instants: int = 6) -> str:
    """Predicted vs measured vs traffic-compensated frequency at a few instants, and the
    status levels each mode reached."""
    # Instants with a measurement; "compared" is the prediction it was judged against (the
    # layout of its moment, or the mean over its identification window).
    measured = [r for r in rows if any(not math.isnan(m.measured_hz) for m in r.modes)]
    pick = measured or list(rows)
    idx = sorted({int(round(i)) for i in np.linspace(0, len(pick) - 1, min(instants,
                                                                           len(pick)))})
    lines = [f"{'t (s)':>8}  {'mode':>4}  {'predicted':>10}  {'compared':>10}  {'measured':>10}  "
             f"{'compensated':>11}  {'bare':>10}  {'dev %':>7}  level",
             "-" * 90]
    for i in idx:
        r = pick[i]
        for m in r.modes:
            def f(v: float, w: int = 10, p: int = 4) -> str:
                return f"{'—':>{w}}" if math.isnan(v) else f"{v:>{w}.{p}f}"
            lines.append(f"{r.t_s:>8.1f}  {m.index:>4}  {f(m.predicted_hz)}  "
                         f"{f(m.compared_hz)}  {f(m.measured_hz)}"
                         f"  {f(m.compensated_hz, 11)}  {f(m.bare_hz)}  "
                         f"{f(m.deviation_percent, 7, 3)}  {m.level}")
    lines.append("")
    n = max(len(r.modes) for r in rows)
    lines.append("levels reached (rows per level):")
    for k in range(n):
        counts = {lv.name: 0 for lv in Level}
        for r in rows:
            if k < len(r.modes):
                counts[r.modes[k].level] = counts.get(r.modes[k].level, 0) + 1
        lines.append(f"  mode {k + 1}: " + ", ".join(f"{lv} {c}" for lv, c in counts.items()
                                                       if c))
    return "\n".join(lines)


def levels_reached(rows: Iterable[Row]) -> set[str]:
    """Every status level any mode reached."""
    return {m.level for r in rows for m in r.modes}


def plot(rows: Sequence[Row], path: str | os.PathLike, *, warn_percent: float,
         error_percent: float, title: str = "") -> None:
    """A PNG: top, predicted frequency of each mode (line) with the ±warn band and the
    measured ones (dots); bottom, traffic-compensated minus bare frequency (%) with the warn and
    error levels — the trace that shows a real change through the traffic."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(len(r.modes) for r in rows)
    t = np.array([r.t_s for r in rows])

    def series(field: str, k: int) -> np.ndarray:
        return np.array([getattr(r.modes[k], field) if k < len(r.modes) else math.nan
                         for r in rows])

    def first_seen(values: np.ndarray) -> np.ndarray:
        """A measurement stays in every row until the next one: draw it once."""
        out = values.copy()
        out[1:][values[1:] == values[:-1]] = math.nan
        return out

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(12, 7.5), sharex=True,
                                   gridspec_kw={"height_ratios": [3, 2]})
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k in range(n):
        c = colors[k % len(colors)]
        p, meas = series("predicted_hz", k), first_seen(series("measured_hz", k))
        ax1.fill_between(t, p * (1 - warn_percent / 100), p * (1 + warn_percent / 100),
                         color=c, alpha=0.18, lw=0, step="post")
        ax1.step(t, p, where="post", color=c, lw=1.2, label=f"mode {k + 1}")
        ax1.plot(t, meas, ".", color=c, ms=3.5)
        shift = (first_seen(series("compensated_hz", k)) / series("bare_hz", k) - 1) * 100
        ax2.plot(t, shift, ".", color=c, ms=3.5, label=f"mode {k + 1}")
    for lv, style in ((warn_percent, "--"), (error_percent, "-")):
        for s in (-1, 1):
            ax2.axhline(s * lv, color="0.4", ls=style, lw=0.8)
    ax1.set_ylabel("frequency (Hz)")
    ax1.set_title(title or "predicted (line, shaded ±warn band) and measured (dots) frequencies")
    ax1.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    ax2.set_ylabel("compensated − bare (%)")
    ax2.set_xlabel("time (s)")
    ax2.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    ax2.set_title(f"traffic-compensated measured frequency vs bare bridge "
                  f"(dashed ±{warn_percent:g} % warn, solid ±{error_percent:g} % error)",
                  fontsize=9)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_control_chart(assessments: Sequence, baseline, path: str | os.PathLike, *,
                       title: str = "", damage_s: float | None = None,
                       origin_s: float | None = None) -> None:
    """The control chart of a series of health assessments, over time (days from
    ``origin_s``, default the first window): the novelty index T² of each window against its
    limit, the drift index (EWMA of the residuals) against its limit, both with the alarm
    windows marked, and each mode's standardised residual against ±z limit. ``damage_s``:
    draw a line where damage began."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    a = list(assessments)
    if not a:
        raise BridgeModalError("control chart: no windows")
    t0 = a[0].end_s if origin_s is None else origin_s
    d = np.array([(x.end_s - t0) / 86400.0 for x in a])
    alarm = np.array(["ERROR" in (x.level,) + tuple(x.mode_levels) for x in a])
    drift = np.array([x.drift for x in a])
    panels = 3 if np.isfinite(drift).any() else 2
    fig, axes = plt.subplots(panels, 1, figsize=(10, 2.6 * panels + 0.6), sharex=True)
    series = [("t2", "t2_limit", "novelty T² (one window)")]
    if panels == 3:
        series.append(("drift", "drift_limit", "drift (EWMA of the residuals)"))
    for ax, (key, lim_key, label) in zip(axes, series):
        v = np.array([getattr(x, key) for x in a])
        lim = np.array([getattr(x, lim_key) for x in a])
        ax.semilogy(d, v, ".", ms=4, color="0.3", label=label)
        ax.semilogy(d, lim, "-", color="tab:red", lw=1, label="limit")
        ax.semilogy(d[alarm], v[alarm], "o", mfc="none", color="tab:red", ms=6,
                    label="window in alarm")
        ax.set_ylabel(key.replace("t2", "Hotelling T²"))
        ax.legend(fontsize=8, loc="upper left")
    ax = axes[-1]
    z = np.array([[x.z[k - 1] for k in baseline.modes] for x in a])
    for j, k in enumerate(baseline.modes):
        ax.plot(d, z[:, j], ".", ms=3, label=f"mode {k}")
    zl = a[-1].z_limit
    if np.isfinite(zl):
        ax.axhline(zl, color="tab:red", lw=1)
        ax.axhline(-zl, color="tab:red", lw=1)
    ax.set_ylabel("residual / σ")
    ax.set_xlabel("days" if origin_s is None else "day")
    ax.legend(fontsize=7, ncol=min(6, len(baseline.modes)), loc="lower left")
    for ax in axes:
        if damage_s is not None:
            ax.axvline((damage_s - t0) / 86400.0, color="k", ls="--", lw=1)
    if title:
        axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_history(h, path: str | os.PathLike, *, title: str = "") -> None:
    """A PNG of a window history (``io.history.HistoryTable``): top, each mode's
    traffic-compensated frequency relative to its median (%); bottom, each span's EI change
    with its ±2σ band (%) — the trend over the months the file holds."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = (h.end_s - h.end_s[0]) / 86400.0 if h.end_s.size else h.end_s
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(12, 7), sharex=True)
    for k in range(h.frequency_hz.shape[1]):
        f = h.frequency_hz[:, k]
        if np.isfinite(f).any():
            ax1.plot(t, (f / np.nanmedian(f) - 1) * 100, ".", ms=3, label=f"mode {k + 1}")
    ax1.set_ylabel("compensated − median (%)")
    ax1.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    ax1.set_title(title or "window history")
    for j in range(h.span_change_percent.shape[1]):
        c, sd = h.span_change_percent[:, j], h.span_std_percent[:, j]
        ok = np.isfinite(c) & np.isfinite(sd)
        if ok.any():
            line, = ax2.plot(t[ok], c[ok], lw=1.2, label=f"span {j}")
            ax2.fill_between(t[ok], c[ok] - 2 * sd[ok], c[ok] + 2 * sd[ok],
                             color=line.get_color(), alpha=0.2, lw=0)
    ax2.axhline(0.0, color="0.4", lw=0.8)
    ax2.set_ylabel("EI change (%), ±2σ")
    ax2.set_xlabel("days since the first window")
    ax2.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
