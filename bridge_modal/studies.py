"""The paper's studies as functions: each vehicle on rigid ground (Table 4), bare and loaded
mode shapes side by side (Figs. 5–7), and one vehicle moved statically across the deck with the
first bridge frequency and VIINF at each position (Figs. 8–9, Eq. 61).

No ROS, no clock; plots are drawn with matplotlib's Agg backend into PNG files.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from bridge_modal.core.indices import viinf_percent
from bridge_modal.core.model import Scenario
from bridge_modal.core.results import ModalResult
from bridge_modal.core.tracking import TrackedModes, track
from bridge_modal.core.vehicle import rigid_ground_frequencies
from bridge_modal.errors import BridgeModalError
from bridge_modal.monitoring import Predictor
from bridge_modal.solver import solve

SHAPE_SAMPLES = 201


# ---- Table 4 ------------------------------------------------------------------------------
@dataclass(frozen=True)
class VehicleFrequencies:
    """A vehicle's natural frequencies with its tyre contacts held fixed (Table 4).

    Attributes:
        id: vehicle id.
        omega_rad_s: the four frequencies, ascending (rad/s).
        nearest_rad_s: the one nearest to the bare bridge's first frequency (rad/s).
        expected_shift: the paper's rule (Sect. 5.2.3): "+" when that nearest one lies below
            the bridge's first frequency (the vehicle raises it), "−" when above.
    """

    id: str
    omega_rad_s: tuple[float, float, float, float]
    nearest_rad_s: float
    expected_shift: str


def vehicle_frequencies(scenario: Scenario) -> tuple[float, list[VehicleFrequencies]]:
    """(bare bridge first frequency in rad/s, each vehicle's rigid-ground frequencies)."""
    if not scenario.vehicles:
        raise BridgeModalError("vehicle-frequencies: the scenario has no vehicles")
    w0 = float(solve(Scenario(scenario.bridge), modes=1).omegas_rad_s[0])
    out = []
    for v in scenario.vehicles:
        w1, w2, w3, w4 = (float(x) for x in np.sort(rigid_ground_frequencies(v)))
        w = (w1, w2, w3, w4)
        near = min(w, key=lambda x: abs(x - w0))
        out.append(VehicleFrequencies(v.id, w, near, "+" if near < w0 else "−"))
    return w0, out


# ---- Figs. 5–7 ----------------------------------------------------------------------------
@dataclass(frozen=True)
class ModePairs:
    """The lowest bare bridge modes and their loaded counterparts.

    Attributes:
        bare: the bare bridge's result (its first ``n`` modes).
        loaded: the loaded bridge's full result up to 1.5 × the n-th bare frequency.
        tracked: which loaded mode is each bare mode (by deck shape).
    """

    bare: ModalResult
    loaded: ModalResult
    tracked: TrackedModes


def mode_pairs(scenario: Scenario, modes: int) -> ModePairs:
    """Bare modes 1…``modes`` and their loaded counterparts, shapes on 201 deck points."""
    bare = solve(Scenario(scenario.bridge), modes=modes, n_samples=SHAPE_SAMPLES)
    top = float(bare.frequencies_hz[-1]) * 1.5
    loaded = solve(scenario, max_frequency_hz=top, n_samples=SHAPE_SAMPLES)
    return ModePairs(bare, loaded, track(scenario.bridge, bare.modes, loaded.modes))


def _aligned(shape: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``shape`` scaled to unit peak, with the sign that best matches ``reference``."""
    s = shape / max(np.max(np.abs(shape)), 1e-300)
    return -s if float(np.dot(s, reference)) < 0 else s


def plot_modes(scenario: Scenario, pairs: ModePairs, path: str | os.PathLike,
               title: str = "") -> None:
    """Bare (left) and loaded (right) deck shapes of each mode, supports and vehicles drawn."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(pairs.bare.modes)
    fig, axes = plt.subplots(n, 2, figsize=(12, 1.9 * n + 0.8), sharex=True, squeeze=False)
    supports = (0.0,) + tuple(np.cumsum(scenario.bridge.spans))
    for k, bm in enumerate(pairs.bare.modes):
        ref = bm.deflection / np.max(np.abs(bm.deflection))
        j = int(pairs.tracked.indices[k])
        for col, (mode, label) in enumerate(((bm, "bare"), (pairs.loaded.modes[j] if j >= 0
                                                             else None, "loaded"))):
            ax = axes[k][col]
            ax.axhline(0, color="0.7", lw=0.6)
            ax.plot(supports, [0] * len(supports), "k^", ms=7, clip_on=False)
            if mode is None:
                ax.text(0.5, 0.5, "no loaded counterpart", transform=ax.transAxes,
                        ha="center")
                continue
            ax.plot(mode.x_m, _aligned(mode.deflection, ref), color="C0" if col == 0 else "C3")
            if col == 1:
                for v in scenario.vehicles:
                    ax.plot([v.x, v.x2], [1.25, 1.25], color="0.3", lw=4,
                            solid_capstyle="butt")
                    ax.plot([v.x, v.x2], [1.1, 1.1], "o", color="0.3", ms=3)
            share = f", bridge share {mode.bridge_energy_fraction:.2f}" if col == 1 else ""
            ax.set_title(f"{label} mode {k + 1}: {mode.frequency_hz:.4f} Hz "
                         f"({mode.omega_rad_s:.2f} rad/s){share}", fontsize=9)
            ax.set_ylim(-1.3, 1.45)
            ax.set_yticks([])
    for ax in axes[-1]:
        ax.set_xlabel("x along the deck (m)")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ---- Figs. 8–9 ----------------------------------------------------------------------------
@dataclass(frozen=True)
class SweepPoint:
    """The first bridge frequency with the swept vehicle's wheel 1 at ``x_m``.

    Attributes:
        vehicle: id of the swept vehicle.
        x_m: position of its wheel 1 (m).
        omega_rad_s, frequency_hz: loaded counterpart of the first bare bridge mode.
        viinf_percent: (ω_v¹ − ω_0¹) / ω_0¹ × 100 (Eq. 61).
        on_deck: whether the vehicle had a wheel on the deck (else it was left out).
    """

    vehicle: str
    x_m: float
    omega_rad_s: float
    frequency_hz: float
    viinf_percent: float
    on_deck: bool


def _sweep_chunk(args: tuple[Scenario, str, Sequence[float]]) -> list[SweepPoint]:
    """Solve consecutive positions with one warm-started predictor (a worker's job)."""
    base, vid, xs = args
    swept = next(v for v in base.vehicles if v.id == vid)
    others = tuple(v for v in base.vehicles if v.id != vid)
    predictor = Predictor(base.bridge, 1)
    w0 = predictor.bare_hz[0] * 2 * math.pi
    out = []
    for x in xs:
        sc = base.with_vehicles(others + (swept.moved_to(float(x)),))
        (f,), result = predictor.predict(sc)
        w = f * 2 * math.pi
        out.append(SweepPoint(vid, float(x), w, f, viinf_percent(w, w0),
                              vid in result.vehicles_on_deck))
    return out


def sweep(scenario: Scenario, vehicle_ids: Sequence[str], positions_m: ArrayLike, *,
          jobs: int = 1, chunk: int = 25,
          progress: Callable[[int], None] | None = None,
          ) -> list[SweepPoint]:
    """Move each vehicle of ``vehicle_ids`` in turn across ``positions_m`` (wheel 1, m).

    The vehicles named are alternatives: while one is swept the others named are removed;
    every vehicle not named stays where it is. Neighbouring positions are solved by one
    warm-started predictor; ``jobs`` > 1 spreads runs of ``chunk`` positions over processes.
    ``progress`` is called with the number of positions done after each run.
    """
    ids = list(dict.fromkeys(vehicle_ids))
    known = {v.id for v in scenario.vehicles}
    for vid in ids:
        if vid not in known:
            raise BridgeModalError(f"sweep: --vehicle: no vehicle {vid!r} in the scenario "
                                   f"(has {', '.join(sorted(known)) or 'none'})")
    xs = [float(x) for x in np.ravel(positions_m)]
    if not xs:
        raise BridgeModalError("sweep: no positions (check --from, --to and --step)")
    tasks = []
    for vid in ids:
        base = scenario.with_vehicles([v for v in scenario.vehicles
                                       if v.id == vid or v.id not in ids])
        tasks += [(base, vid, xs[i:i + chunk]) for i in range(0, len(xs), chunk)]
    results: list[list[SweepPoint]] = []
    if jobs <= 1:
        for t in tasks:
            results.append(_sweep_chunk(t))
            if progress:
                progress(len(t[2]))
    else:
        import multiprocessing as mp
        # fork: the workers share the loaded package (and its compiled kernel) for free.
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp
        with ctx.Pool(jobs) as pool:
            for t, r in zip(tasks, pool.imap(_sweep_chunk, tasks)):
                results.append(r)
                if progress:
                    progress(len(t[2]))
    return [p for r in results for p in r]


def positions(start_m: float, stop_m: float, step_m: float) -> np.ndarray:
    """start, start + step, … up to and including stop (m)."""
    for name, v in (("--from", start_m), ("--to", stop_m), ("--step", step_m)):
        if not math.isfinite(v):
            raise BridgeModalError(f"sweep: {name}: must be finite, got {v!r}")
    if not step_m > 0:
        raise BridgeModalError(f"sweep: --step: must be > 0, got {step_m!r}")
    if stop_m < start_m:
        raise BridgeModalError(f"sweep: --to: must be ≥ --from ({start_m:g}), got {stop_m:g}")
    n = int(math.floor((stop_m - start_m) / step_m * (1 + 1e-12))) + 1
    if n > 1_000_000:
        raise BridgeModalError(f"sweep: {n} positions is too many (at most 1000000)")
    return start_m + step_m * np.arange(n)


def write_sweep_csv(points: Sequence[SweepPoint], path: str | os.PathLike) -> None:
    """One line per vehicle and position."""
    import csv
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["vehicle", "x_m", "omega_rad_s", "frequency_hz", "viinf_percent",
                    "on_deck"])
        for p in points:
            w.writerow([p.vehicle, f"{p.x_m:.6g}", f"{p.omega_rad_s:.10g}",
                        f"{p.frequency_hz:.10g}", f"{p.viinf_percent:.8g}",
                        str(p.on_deck).lower()])


def plot_sweep(scenario: Scenario, points: Sequence[SweepPoint], path: str | os.PathLike,
               title: str = "") -> None:
    """VIINF against the position of wheel 1, one curve per vehicle (Fig. 9 style)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.8))
    for vid in dict.fromkeys(p.vehicle for p in points):
        pts = [p for p in points if p.vehicle == vid]
        ax.plot([p.x_m for p in pts], [p.viinf_percent for p in pts], label=vid, lw=1.4)
    for s in (0.0,) + tuple(np.cumsum(scenario.bridge.spans)):
        ax.axvline(s, color="0.6", lw=0.8, ls=":")
    ax.axhline(0, color="0.3", lw=0.8)
    ax.set_xlabel("position of wheel 1 (m); dotted: supports")
    ax.set_ylabel("VIINF (%)  (Eq. 61)")
    ax.set_title(title or "first bridge frequency with one vehicle, against its position",
                 fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_vehicle_frequencies(w0: float, table: Sequence[VehicleFrequencies],
                             path: str | os.PathLike) -> None:
    """Each vehicle's four rigid-ground frequencies against the bridge's first (log scale)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 0.6 * len(table) + 1.8))
    for i, row in enumerate(table):
        ax.plot(row.omega_rad_s, [i] * 4, "o", color="C0")
        ax.plot([row.nearest_rad_s], [i], "o", mfc="none", mec="C3", ms=11)
    ax.axvline(w0, color="C3", lw=1, label=f"bare bridge ω₀¹ = {w0:.2f} rad/s")
    ax.set_xscale("log")
    ax.set_yticks(range(len(table)), [r.id for r in table])
    ax.set_xlabel("natural frequency on rigid ground (rad/s); circled: nearest to ω₀¹")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
