"""The monitor's health judgement, window by window: training a baseline, then assessing each
identified window against it.

States:

* ``NO_BASELINE`` — no baseline, not training: modes are reported as TRAINING (STALE level),
  never OK: nothing says what healthy looks like yet.
* ``TRAINING`` — collecting windows of healthy operation (started by a service call, the CLI,
  or at start when ``baseline_training_windows`` > 0 and no baseline exists). A baseline that
  already exists keeps assessing meanwhile.
* ``MONITORING`` — each window's traffic-compensated frequencies (measured × bare ÷ window-mean
  prediction) and temperature are compared with the baseline: residuals, Hotelling T² with its
  limit, per-mode limits, k-of-n persistence (:mod:`~bridge_modal.monitoring.alarms`).

Storage (the training windows as they come, the baseline when training stops) is delegated to
a ``store`` (``bridge_modal.workflows.baseline_file.BaselineStore``); a store that fails (full
disk) is reported, and nothing in memory is lost. Times are stamps (s) passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol, Sequence

import numpy as np
from numpy.typing import ArrayLike

from bridge_modal.errors import BridgeModalError
from bridge_modal.interface import MAX_TRAINING
from bridge_modal.monitoring.alarms import Ewma, Limits, Persistence, ewma_scale
from bridge_modal.levels import Level
from bridge_modal.monitoring.baseline import MODELS, Baseline, TrainingSet, fit_baseline
from bridge_modal.monitoring.temperature import WindowTemperature

#: A temperature this far outside the training range (°C) is flagged as an extrapolation.
EXTRAPOLATION_C = 3.0


@dataclass(frozen=True)
class HealthSettings:
    """The alarm side's parameters.

    Attributes:
        baseline_file: where the baseline is kept ("" disables the health judgement).
        model: "temperature", "factor" or "mean".
        factors: retained components of the factor model.
        false_alarm_days: one false alarm per this many days (stated rate).
        k, n: persistence: alarm when k of the last n windows exceed.
        ewma_lambda: weight of the newest window in the drift index (0: no drift index).
        training_windows: > 0: train automatically (when no baseline exists) and stop after
            this many windows.
        bridge: the monitored bridge's fingerprint (a baseline for another is refused).
        modes: how many bare modes the monitor predicts.
    """

    baseline_file: str = ""
    model: str = "temperature"
    factors: int = 1
    false_alarm_days: float = 30.0
    k: int = 2
    n: int = 3
    ewma_lambda: float = 0.1
    training_windows: int = 0
    bridge: dict | None = None
    modes: int = 5

    def check(self) -> "HealthSettings":
        """Self, validated (BridgeModalError naming the parameter)."""
        if self.model not in MODELS:
            raise BridgeModalError(f"baseline_model: expected one of {', '.join(MODELS)}, got "
                                   f"{self.model!r}")
        if not (isinstance(self.false_alarm_days, (int, float)) and
                math.isfinite(self.false_alarm_days) and self.false_alarm_days > 0):
            raise BridgeModalError(f"false_alarm_days: must be > 0, got "
                                   f"{self.false_alarm_days!r}")
        if not (1 <= self.k <= self.n <= 100):
            raise BridgeModalError(f"alarm_persistence: needs 1 ≤ k ≤ n ≤ 100, got "
                                   f"[{self.k}, {self.n}]")
        if not (isinstance(self.ewma_lambda, (int, float)) and 0 <= self.ewma_lambda < 1):
            raise BridgeModalError(f"ewma_lambda: must be in [0, 1) (0: off), got "
                                   f"{self.ewma_lambda!r}")
        if not 0 <= self.training_windows <= MAX_TRAINING:
            raise BridgeModalError(f"baseline_training_windows: must be in 0…{MAX_TRAINING}, "
                                   f"got {self.training_windows!r}")
        if self.model == "factor" and not 1 <= self.factors < self.modes:
            raise BridgeModalError(f"baseline_factors: must be in 1…{self.modes - 1}, got "
                                   f"{self.factors!r}")
        return self


class Store(Protocol):
    """Where training windows and baselines are kept (see ``workflows.baseline_file``)."""

    def exists(self) -> bool: ...

    def load(self) -> Baseline: ...

    def training_windows(self) -> list | None: ...

    def append_training(self, end_s: float, frequency_hz: ArrayLike,
                        temperature_c: float) -> None: ...

    def save_baseline(self, baseline: Baseline) -> str: ...


@dataclass(frozen=True)
class Assessment:
    """One window judged.

    Attributes:
        end_s: the window's end stamp (s).
        state: NO_BASELINE, TRAINING or MONITORING (at the time of the window).
        level: the novelty level: "OK", "WARN" (this window exceeds), "ERROR" (k of the last n
            exceed), or "STALE" (not assessed: no baseline, no temperature, too few modes).
        message: what a reader of /diagnostics needs to know.
        temperature_c: the window's temperature (°C; NaN if none).
        frequency_hz: the traffic-compensated frequency of each monitored mode (Hz; NaN).
        expected_hz, residual_hz, z: the baseline's figure, measured − expected, and that in
            units of its σ, per mode (NaN where not assessed).
        mode_levels: per mode: "OK", "WARN", "ERROR" or "STALE" (TRAINING / missing).
        t2, t2_limit, dof: the novelty index, its limit and its dimension.
        z_limit: the per-mode limit on |z|.
        training_windows: windows collected by the current training (0 when not training).
        drift, drift_limit: the drift index (EWMA of the residuals) and its limit (NaN: off).
        lost: modes lost: not identified in as many consecutive windows (while other modes
            were) as a healthy bridge would miss them at most once in the stated false-alarm
            time, going by how often the training missed them (see ``lost_after``).
    """

    end_s: float
    state: str
    level: str
    message: str
    temperature_c: float
    frequency_hz: tuple[float, ...]
    expected_hz: tuple[float, ...]
    residual_hz: tuple[float, ...]
    z: tuple[float, ...]
    mode_levels: tuple[str, ...]
    t2: float = math.nan
    t2_limit: float = math.nan
    dof: int = 0
    z_limit: float = math.nan
    training_windows: int = 0
    drift: float = math.nan
    drift_limit: float = math.nan
    lost: tuple[int, ...] = ()


def lost_after(baseline: Baseline, rate_per_window: float) -> tuple[float, ...]:
    """Per mode of ``baseline``, the consecutive windows without it (while others are found)
    after which it counts as lost. With q how often the training missed it
    (:meth:`Baseline.miss_share`), the fewest L with q^L ≤ (r/3m)·q, where r is the stated rate
    per window (``rate_per_window``) and r/3m the per-mode alarms' share of it: a mode is
    either found (and judged against its limit, which spends (r/3m) of the found windows) or
    missed, so the two together keep to r/3m. Never fewer than 2 windows (one miss is never an
    alarm) nor than one more than the training's longest run of misses (misses come in runs);
    inf when the baseline does not say how often it was found."""
    m = len(baseline.modes)
    out = []
    for j in range(m):
        q = baseline.miss_share(j)
        if not (math.isfinite(q) and 0 < q < 1 and 0 < rate_per_window < 1):
            out.append(math.inf)
            continue
        budget = rate_per_window / (3.0 * m) * q
        L = math.ceil(math.log(budget) / math.log(q) - 1e-9)
        run = baseline.longest_miss[j] + 1 if baseline.longest_miss else 0
        out.append(float(max(2, L, run)))
    return tuple(out)


def check_baseline(baseline: Baseline, settings: HealthSettings, where: str) -> Baseline:
    """``baseline`` if it fits the monitor (bridge, modes), else BridgeModalError."""
    mine, theirs = settings.bridge, baseline.bridge
    if mine is not None and theirs is not None:
        for key in ("spans", "flexural_rigidity", "mass_per_length"):
            a, b = np.atleast_1d(np.asarray(mine.get(key), float)), \
                np.atleast_1d(np.asarray(theirs.get(key), float))
            if a.shape != b.shape or not np.allclose(a, b, rtol=1e-9):
                raise BridgeModalError(f"{where}: baseline is for another bridge ({key} "
                                       f"{list(b)} against this bridge's {list(a)})")
    if max(baseline.modes) > settings.modes:
        raise BridgeModalError(f"{where}: baseline covers modes {list(baseline.modes)}; the "
                               f"monitor predicts {settings.modes}")
    return baseline


def limits_for(baseline: Baseline, settings: HealthSettings,
               later_t_s: Sequence[float] = (), later_residual_hz=None) -> Limits:
    """The alarm limits of ``baseline`` at the settings' stated rate and persistence,
    calibrated on its cross-validated training residuals and on ``later_residual_hz``
    (windows, modes of the baseline; Hz) judged against it during a later training segment
    at ``later_t_s`` (s) — see :mod:`~bridge_modal.monitoring.calibration`. A baseline that
    keeps no calibration windows gets the Gaussian limits, flagged as not verified."""
    from bridge_modal.monitoring import calibration as cal
    gauss = Limits.of(baseline.window_period_s, settings.false_alarm_days, settings.k,
                      settings.n, len(baseline.modes), min(baseline.windows))
    t = np.concatenate([baseline.cv_t_s, np.asarray(later_t_s, float)])
    m = len(baseline.modes)
    R = np.concatenate([baseline.cv_residuals_hz.reshape(-1, m),
                        np.asarray(later_residual_hz if later_residual_hz is not None else
                                   np.zeros((0, m)), float).reshape(-1, m)])
    if t.size == 0:
        none = cal.Calibration(gauss.rate_per_window, math.inf, (0.0, 1.0), 0, 0.0, (), "none")
        return replace(gauss, calibration=none)
    order = np.argsort(t, kind="stable")
    t, R = t[order], R[order]
    rho = cal.lag1_correlation(t, R, np.sqrt(np.diag(baseline.residual_cov)),
                               baseline.window_period_s)
    lam = settings.ewma_lambda
    sc = cal.scores(baseline, R, rho, settings.k, settings.n, lam)
    source = "cross-validated training residuals" + (
        f" and {len(later_t_s)} windows of a later training" if len(later_t_s) else "")
    c = cal.calibrate(sc, gauss.rate_per_window, rho, t.size, source)
    return replace(gauss, q_t2=c.alarms[0].q, q_mode=c.alarms[1].q, q_drift=c.alarms[2].q,
                   calibration=c)


class HealthMonitor:
    """Training and assessment (see the module doc)."""

    def __init__(self, settings: HealthSettings, baseline: Baseline | None = None,
                 store: Store | None = None):
        self.settings = settings.check()
        self.store = store
        self.baseline: Baseline | None = None
        self.limits: Limits | None = None
        self._t2 = Persistence(settings.k, settings.n)
        self._modes: list[Persistence] = []
        self._ewma: Ewma | None = None
        self.training: list[tuple[float, tuple[float, ...], float]] | None = None
        # What the store or the start met ("" / "OK" when nothing): stands until cleared by a
        # baseline fitted and saved.
        self.problem, self.problem_level = "", "OK"
        if baseline is not None:
            self.use(baseline)

    # --- state ---------------------------------------------------------------------------
    @property
    def _limits(self) -> Limits:
        # Set with the baseline (use): what judges a window has both.
        assert self.limits is not None, "no baseline in use"
        return self.limits

    @property
    def state(self) -> str:
        """NO_BASELINE, TRAINING or MONITORING."""
        if self.training is not None:
            return "TRAINING"
        return "MONITORING" if self.baseline is not None else "NO_BASELINE"

    def use(self, baseline: Baseline) -> None:
        """Assess against ``baseline`` from now on (persistence restarts)."""
        check_baseline(baseline, self.settings, "baseline")
        s = self.settings
        self.limits = limits_for(baseline, s)
        self.baseline = baseline
        self._t2 = Persistence(s.k, s.n)
        self._modes = [Persistence(s.k, s.n) for _ in baseline.modes]
        self._ewma = Ewma(len(baseline.modes), s.ewma_lambda, min(baseline.windows),
                          self.limits.lag1_correlation) \
            if s.ewma_lambda > 0 else None
        self._missed = [0] * len(baseline.modes)
        self._lost_after = lost_after(baseline, self.limits.rate_per_window)
        # Windows judged against this baseline during a later training segment: healthy by
        # the operator's word and unseen by the fit, so they calibrate the limits further.
        self._later: list[tuple[float, np.ndarray]] = []
        self._calibrated_on = 0

    def _recalibrate(self) -> None:
        """Limits from the training's residuals and the later windows so far (the EWMA's
        state is kept; its scale follows the new lag-1 correlation)."""
        b = self.baseline
        assert b is not None
        self.limits = limits_for(b, self.settings, [t for t, _ in self._later],
                                 np.array([r for _, r in self._later]))
        self._calibrated_on = len(self._later)
        if self._ewma is not None:
            self._ewma.scale = ewma_scale(self._ewma.lam, self.limits.lag1_correlation,
                                          min(b.windows))

    def intervention(self, end_s: float, new_training: bool = True) -> str:
        """A known intervention (maintenance, a new sensor) at ``end_s`` (s): the drift
        index and the persistence counts start again from nothing and, with
        ``new_training``, a new training segment starts (windows of an unfinished training
        are set aside: they describe the bridge before the intervention). The baseline in
        use keeps judging."""
        s = self.settings
        if self._ewma is not None:
            self._ewma.reset()
        self._t2 = Persistence(s.k, s.n)
        self._modes = [Persistence(s.k, s.n) for _ in (self.baseline.modes if self.baseline
                                                        else ())]
        self._missed = [0] * len(self._modes)
        if not new_training:
            return f"intervention at {end_s:.3f} s: drift index and persistence reset"
        dropped = len(self.training) if self.training is not None else 0
        if self.store is not None and hasattr(self.store, "retire_training"):
            try:
                self.store.retire_training()
            except OSError as exc:
                self.problem, self.problem_level = (f"training log not set aside: "
                                                    f"{exc.strerror}"), "ERROR"
        self.training = []
        return (f"intervention at {end_s:.3f} s: drift index and persistence reset; a new "
                f"training segment started" + (f" ({dropped} windows of the unfinished one "
                                               "set aside)" if dropped else ""))

    def start_training(self, resume: Sequence[tuple[float, Sequence[float], float]] = ()
                       ) -> str:
        """Start collecting training windows (``resume``: windows already collected, e.g.
        read back from the store after a restart). BridgeModalError if already training."""
        if self.training is not None:
            raise BridgeModalError(f"training: already running ({len(self.training)} windows "
                                   "collected)")
        self.training = [(float(t), tuple(float(x) for x in f), float(T))
                         for t, f, T in resume][-MAX_TRAINING:]
        b = self.baseline
        if b is not None and self.training:
            # Windows of a training resumed after a restart were judged against this baseline:
            # they calibrate it again, as they did before the restart.
            cols = [k - 1 for k in b.modes]
            for t, f, T in self.training:
                if len(f) <= max(cols) or (b.needs_temperature and not math.isfinite(T)):
                    continue
                r = b.residuals(np.asarray(f, float)[cols], T)
                if np.isfinite(r).any():
                    self._later.append((t, r))
            if self._later:
                self._recalibrate()
        return f"training started ({len(self.training)} windows collected)"

    def training_set(self) -> TrainingSet:
        """The collected windows as a :class:`TrainingSet`."""
        rows = sorted(self.training or [])
        m = self.settings.modes
        if not rows:
            return TrainingSet.of([], np.zeros((0, m)), [])
        return TrainingSet.of([r[0] for r in rows], [r[1] for r in rows],
                              [r[2] for r in rows])

    def stop_training(self) -> Baseline:
        """Fit the baseline from the collected windows, store it, use it. BridgeModalError
        (training goes on, nothing lost) when too few windows; a store failure is raised as
        BridgeModalError after the baseline is in use (it is then kept in memory only)."""
        if self.training is None:
            raise BridgeModalError("training: not running")
        s = self.settings
        baseline = fit_baseline(self.training_set(), s.model, factors=s.factors,
                                bridge=s.bridge)
        self.training = None
        self.use(baseline)
        if self.store is not None:
            try:
                self.store.save_baseline(baseline)
            except (OSError, BridgeModalError) as exc:
                self.problem, self.problem_level = f"baseline not saved: {exc}", "ERROR"
                raise BridgeModalError(self.problem) from None
        self.problem, self.problem_level = "", "OK"
        return baseline

    # --- one window ----------------------------------------------------------------------
    def assess(self, end_s: float, frequency_hz: ArrayLike,
               temperature: WindowTemperature | None) -> Assessment:
        """Judge one window: ``frequency_hz`` per bare mode 1…modes (traffic-compensated, Hz,
        NaN where not identified or not graded), its temperature. Collected when training;
        assessed when a baseline exists."""
        f_all = np.asarray(frequency_hz, float)
        T = temperature.mean_c if temperature is not None else math.nan
        notes = []
        if temperature is not None and temperature.stale:
            notes.append("stale temperature sensor(s): " + ", ".join(temperature.stale))
        if self.training is not None:
            self._collect(end_s, f_all, T, notes)
        b = self.baseline
        n_train = len(self.training) if self.training is not None else 0
        m = len(f_all)
        nan = (math.nan,) * m

        def not_assessed(msg: str) -> Assessment:
            return Assessment(end_s, self.state, "STALE", "; ".join([msg] + notes), T,
                              tuple(f_all), nan, nan, nan, ("STALE",) * m,
                              training_windows=n_train)
        if b is None:
            return not_assessed(
                f"TRAINING: {n_train} windows collected, no baseline yet" if n_train or
                self.training is not None else "TRAINING needed: no baseline (start it with "
                "the start_training service or `bridge-modal baseline fit`)")
        cols = [k - 1 for k in b.modes]
        f = f_all[cols]
        if b.needs_temperature and not math.isfinite(T):
            return not_assessed("not assessed: no valid temperature for the window")
        lo, hi = b.temperature_range_c
        if math.isfinite(T) and math.isfinite(lo) and not (lo - EXTRAPOLATION_C <= T <= hi +
                                                           EXTRAPOLATION_C):
            notes.append(f"temperature {T:.1f} °C outside the training range "
                         f"{lo:.1f}…{hi:.1f} °C: extrapolated")
        r = b.residuals(f, T)
        expected = f - r if b.model == "factor" else b.expected(T)
        z = r / np.sqrt(np.diag(b.residual_cov))
        t2, p = b.t2(r)
        t2_limit = self._limits.t2_limit(p)
        out_exp, out_r, out_z, levels, lost = self._per_mode(cols, f, r, z, expected, m)
        level, msg, drift, drift_limit = self._window_level(r, z, expected, t2, p, t2_limit)
        if self.training is not None and np.isfinite(r).any():
            self._learn_later(end_s, r)
        if lost:
            n_tr = b.training_windows
            msg = "; ".join(
                [f"ALARM: mode {b.modes[j]} lost — not identified in the last "
                 f"{self._missed[j]} windows; the training found it in {b.found[j]} of {n_tr}"
                 for j in lost] + ([msg] if level != "STALE" else []))
            level = "ERROR"
        return Assessment(end_s, self.state, level, "; ".join([msg] + notes), float(T),
                          tuple(float(x) for x in f_all),
                          tuple(out_exp), tuple(out_r), tuple(out_z), tuple(levels), t2,
                          t2_limit, p, self._limits.z_limit, n_train, drift, drift_limit,
                          tuple(b.modes[j] for j in lost))

    def _collect(self, end_s: float, f_all: np.ndarray, T: float, notes: list) -> None:
        """A training window: kept (and stored), and the baseline fitted once the settings'
        ``training_windows`` are in (what happened goes into ``notes``)."""
        assert self.training is not None
        self.training.append((float(end_s), tuple(float(x) for x in f_all), float(T)))
        del self.training[:-MAX_TRAINING]
        if self.store is not None:
            try:
                self.store.append_training(end_s, f_all, T)
            except (OSError, BridgeModalError) as exc:
                self.problem = f"training window not stored (kept in memory): {exc}"
                self.problem_level = "ERROR"
        auto = self.settings.training_windows
        if auto and len(self.training) >= auto:
            try:
                self.stop_training()
                notes.append(f"training stopped after {auto} windows: baseline fitted")
            except BridgeModalError as exc:
                notes.append(str(exc))

    def _per_mode(self, cols: list[int], f: np.ndarray, r: np.ndarray, z: np.ndarray,
                  expected: np.ndarray, m: int) -> tuple[list, list, list, list, list]:
        """Per bare mode 1…m: the expectation, residual (Hz), z and level (each mode's own
        k-of-n persistence), and the baseline modes (0-based) lost — missing, while others
        are found, for longer than a healthy bridge misses them."""
        nan = [math.nan] * m
        out_exp, out_r, out_z = list(nan), list(nan), list(nan)
        levels = ["STALE"] * m
        found = np.isfinite(f)
        lost = []
        for j, c in enumerate(cols):
            out_exp[c] = float(expected[j])
            if math.isfinite(r[j]):
                out_r[c], out_z[c] = float(r[j]), float(z[j])
                levels[c] = self._modes[j].push(abs(z[j]) > self._limits.z_limit)
            # A mode missing while others are found is evidence (a window with none found is
            # a data problem, and says nothing about any one mode).
            if found[j]:
                self._missed[j] = 0
            elif found.any():
                self._missed[j] += 1
                if self._missed[j] >= self._lost_after[j]:
                    levels[c] = "ERROR"
                    lost.append(j)
        return out_exp, out_r, out_z, levels, lost

    def _window_level(self, r: np.ndarray, z: np.ndarray, expected: np.ndarray, t2: float,
                      p: int, t2_limit: float) -> tuple[str, str, float, float]:
        """The window's level and message from the novelty (T², k-of-n) and the drift
        (EWMA); and the drift index and its limit (NaN without a drift alarm)."""
        b, lim = self.baseline, self._limits
        assert b is not None
        drift = drift_limit = math.nan
        if self._ewma is not None:
            drift, q = b.t2(self._ewma.push(r))
            drift_limit = lim.ewma_limit(q, self._ewma.lam)
        drifting = math.isfinite(drift_limit) and drift > drift_limit
        if p >= 1 and math.isfinite(t2_limit):
            level = self._t2.push(t2 > t2_limit)
            msg = {"OK": "healthy", "WARN": "novelty above its limit in this window",
                   "ERROR": f"ALARM: novelty above its limit in {self._t2.count} of the last "
                            f"{self.settings.n} windows"}[level]
            worst = max((j for j in range(len(z)) if math.isfinite(z[j])),
                        key=lambda j: abs(z[j]), default=None)
            if level != "OK" and worst is not None:
                msg += f" (largest: mode {b.modes[worst]}, {z[worst]:+.1f} σ)"
        else:
            level, msg = "STALE", "not assessed: too few modes identified"
        if drifting:
            assert self._ewma is not None
            sd = np.sqrt(np.diag(b.residual_cov))
            j = int(np.argmax(np.abs(self._ewma.z / sd)))      # the mode furthest off, in σ
            msg = (f"ALARM: drift — the residuals' running mean is beyond its limit (largest: "
                   f"mode {b.modes[j]}, {self._ewma.z[j] / expected[j] * 100:+.2f} %)"
                   + ("" if level != "ERROR" else "; " + msg))
            level = "ERROR"
        return level, msg, drift, drift_limit

    def _learn_later(self, end_s: float, r: np.ndarray) -> None:
        """A window judged during a later training segment joins the calibration (limits
        re-taken every 10 windows or 5 %)."""
        self._later.append((float(end_s), np.array(r, float)))
        del self._later[:-MAX_TRAINING]
        if len(self._later) >= max(self._calibrated_on + 10, 1.05 * self._calibrated_on):
            self._recalibrate()

    def status(self, prefix: str, assessment: Assessment | None,
               hardware_id: str = "") -> dict:
        """The ``<prefix>: health`` diagnostics status (dict as in ``diagnostics_report``)."""
        a = assessment
        state = self.state
        if a is None:
            level = "STALE"
            text = ("TRAINING: waiting for the first measurement window" if state == "TRAINING"
                    else "waiting for the first measurement window" if self.baseline
                    else "TRAINING needed: no baseline (start_training service, or "
                         "`bridge-modal baseline fit`)")
        elif a.state == "TRAINING" and state == "MONITORING":
            # The last window was judged while training; the fit came after it.
            model = self.baseline.model if self.baseline is not None else ""
            level, text = "STALE", (f"baseline fitted ({model} model); the next "
                                    "window is the first judged against it")
        else:
            level, text = a.level, a.message
        if state == "NO_BASELINE":
            # No baseline and no training: nothing can be judged — a WARN, as documented.
            level = "WARN"
        if self.problem:
            text = f"{self.problem}; {text}"
            if self.problem_level == "ERROR" or (self.problem_level == "WARN" and level == "OK"):
                level = self.problem_level
        b, lim = self.baseline, self.limits
        values = [("state", state), ("baseline_file", self.settings.baseline_file),
                  ("baseline_model", b.model if b else ""),
                  ("training_windows", str(len(self.training) if self.training is not None
                                           else 0)),
                  ("false_alarm_days", f"{self.settings.false_alarm_days:g}"),
                  ("persistence", f"{self.settings.k} of {self.settings.n}"),
                  ("ewma_lambda", f"{self.settings.ewma_lambda:g}"),
                  ("false_alarm_rate_per_window", f"{lim.rate_per_window:.6g}" if lim else "")]
        cal = lim.calibration if lim is not None else None
        if cal is not None and b is not None:
            promise = cal.promise(b.window_period_s)
            lo, hi = cal.rate_interval_per_window
            values += [("stated_rate_per_window", f"{cal.stated_rate_per_window:.6g}"),
                       ("supported_rate_per_window", _fmt(cal.supported_rate_per_window)),
                       ("rate_interval_per_window", f"{lo:.4g}…{hi:.4g}"),
                       ("calibration", ", ".join(f"{c.alarm} {c.method}" for c in cal.alarms)
                        or cal.source),
                       ("promise", promise)]
            if not cal.supported:
                text = f"{text}; {promise}"   # never silently promised
        if a is not None:
            values += [("window_end_s", f"{a.end_s:.9f}"),
                       ("temperature_c", _fmt(a.temperature_c)), ("t2", _fmt(a.t2)),
                       ("t2_limit", _fmt(a.t2_limit)), ("t2_dof", str(a.dof)),
                       ("z_limit", _fmt(a.z_limit)), ("drift", _fmt(a.drift)),
                       ("drift_limit", _fmt(a.drift_limit)),
                       ("lost_modes", ",".join(str(k) for k in a.lost))]
            for k, (r, z) in enumerate(zip(a.residual_hz, a.z), 1):
                values += [(f"residual_hz_{k}", _fmt(r)), (f"z_{k}", _fmt(z))]
        return {"level": Level[level], "name": f"{prefix}: health", "message": text,
                "hardware_id": hardware_id or prefix,
                "values": [{"key": k, "value": v} for k, v in values]}


    def with_settings(self, settings: HealthSettings) -> "HealthMonitor":
        """The same monitor under new alarm parameters (baseline and training kept; the
        limits are recomputed)."""
        new = HealthMonitor(settings, None, self.store)
        if self.baseline is not None:
            new.use(self.baseline)
        new.training, new.problem, new.problem_level = (self.training, self.problem,
                                                       self.problem_level)
        if self.baseline is not None and self._later:
            new._later = list(self._later)
            new._recalibrate()
        return new


def _fmt(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.10g}"


def open_health(settings: HealthSettings, store: Store | None
                ) -> tuple[HealthMonitor, str, str]:
    """The health monitor at start, with the level ("OK", "WARN", "ERROR") and text of what
    its start met: the stored baseline loaded (a missing one is WARN; a corrupt one, or one
    for another bridge or other modes, is ERROR and left untouched), an unfinished training
    resumed, or training started automatically (``training_windows`` > 0, no baseline)."""
    health = HealthMonitor(settings, None, store)
    if store is None:
        return health, "OK", ""
    level, notes = "OK", []
    if store.exists():
        try:
            health.use(check_baseline(store.load(), settings, f"baseline_file "
                                                            f"{settings.baseline_file!r}"))
        except BridgeModalError as exc:
            level = "ERROR"
            notes.append(f"{exc}; the file is left as it is, monitoring goes on without a "
                         "baseline")
    else:
        level = "WARN"
        notes.append(f"baseline_file {settings.baseline_file!r}: no baseline yet")
    try:
        resume = store.training_windows()
    except OSError as exc:
        resume = None
        level = "ERROR"
        notes.append(f"training log unreadable: {exc.strerror}")
    if resume is not None:
        health.start_training(resume)
        notes.append(f"training resumed with {len(resume)} windows")
    elif health.baseline is None and settings.training_windows > 0 and level != "ERROR":
        health.start_training()
        notes.append(f"training started: the baseline is fitted after "
                     f"{settings.training_windows} windows")
        level = "OK"            # a first start that trains itself is how it should be
    health.problem = "; ".join(notes) if level != "OK" else ""
    health.problem_level = level
    return health, level, "; ".join(notes)


def assess_series(baseline: Baseline, settings: HealthSettings, t_s: Sequence[float],
                  frequency_hz: np.ndarray, temperature_c: Sequence[float],
                  interventions_s: Sequence[float] = ()) -> list[Assessment]:
    """Judge a series of windows in time order against ``baseline`` (stamps s; frequencies
    Hz per window and monitored mode 1…m, as the node would have them; temperatures °C).
    At each of ``interventions_s`` (s) the drift index and the persistence restart (no
    training segment offline: the windows after it are judged, not learnt)."""
    h = HealthMonitor(replace(settings, training_windows=0), baseline)
    F = np.asarray(frequency_hz, float)
    pending = sorted(float(x) for x in interventions_s)
    out = []
    for i, t in enumerate(np.asarray(t_s, float)):
        while pending and pending[0] <= t:
            h.intervention(pending.pop(0), new_training=False)
        T = float(temperature_c[i])
        out.append(h.assess(float(t), F[i], WindowTemperature(T, int(math.isfinite(T)))))
    return out


@dataclass(frozen=True)
class AlarmSummary:
    """How a series of assessments went.

    Attributes:
        windows, assessed: windows given, and judged (not STALE).
        exceeded: windows whose T² or some mode exceeded its limit (WARN or worse).
        alarm_windows: windows at ERROR (k of the last n exceeded).
        episodes: runs of consecutive alarm windows (what a person is called out for).
        first_alarm_s: stamp of the first alarm window (s; NaN: none).
        rate_per_window: alarm_windows / assessed.
        stated_rate_per_window: the baseline's stated rate.
        lost_windows: windows in which some mode was lost (they are alarm windows too).
        lost_modes: the modes lost in any window, ascending.
    """

    windows: int
    assessed: int
    exceeded: int
    alarm_windows: int
    episodes: int
    first_alarm_s: float
    rate_per_window: float
    stated_rate_per_window: float
    lost_windows: int = 0
    lost_modes: tuple[int, ...] = ()


def summarise(assessments: Sequence[Assessment], stated_rate_per_window: float = math.nan
              ) -> AlarmSummary:
    """The :class:`AlarmSummary` of ``assessments`` (a window is in alarm when its novelty or
    any mode is at ERROR)."""
    assessed = exceeded = alarms = episodes = lost_windows = 0
    lost: set[int] = set()
    first = math.nan
    prev = False
    for a in assessments:
        lost_windows += bool(a.lost)
        lost.update(a.lost)
        levels = (a.level,) + tuple(a.mode_levels)
        judged = a.level != "STALE" or any(x != "STALE" for x in a.mode_levels)
        alarm = "ERROR" in levels
        assessed += judged
        exceeded += any(x in ("WARN", "ERROR") for x in levels)
        alarms += alarm
        if alarm and not prev:
            episodes += 1
            if not math.isfinite(first):
                first = a.end_s
        prev = alarm
    return AlarmSummary(len(assessments), assessed, exceeded, alarms, episodes, first,
                        alarms / assessed if assessed else math.nan, stated_rate_per_window,
                        lost_windows, tuple(sorted(lost)))
