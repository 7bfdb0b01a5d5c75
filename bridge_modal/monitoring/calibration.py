"""Alarm limits calibrated on the training's own residuals, and what rate they can promise.

The Gaussian limits of :mod:`~bridge_modal.monitoring.alarms` are exact for independent
Gaussian residuals. Real residuals are neither: heavy-tailed (mis-identified windows, events
the model does not know) and correlated from window to window (weather lasts hours, traffic
has a daily rhythm), so on the guyed mast the Gaussian limits alarm at 55× the stated rate.
Here each of the three alarms is calibrated on healthy windows the baseline did not see —
the cross-validated residuals of its training, and windows judged during a later training
segment — by the statistic that decides it:

* per window, the alarm's **surprise** ``s = −ln P₀(statistic ≥ value)`` under the Gaussian
  model (the F law of T², Student's t of one mode's z, χ² of the drift index), so that a
  limit is one number θ for any number of modes present;
* with k-of-n persistence the window is in alarm when the k-th largest surprise of its last n
  windows exceeds θ: that order statistic ``M`` is what is calibrated, so the serial
  correlation of exceedances (which makes "2 of 3" far likelier than 3q²) is in the data,
  not assumed away; the per-mode alarm takes the largest ``M`` over the modes (no Bonferroni);
* the drift index's variance is that of an EWMA of AR(1) residuals, with the lag-1
  correlation ρ estimated from the training:
  ``λ/(2−λ) · (1+(1−λ)ρ)/(1−(1−λ)ρ) + (1+ρ)/((1−ρ) N)`` times Σ.

**The limit** for an alarm's share s of the stated rate (a third each): when the training
holds that quantile — at least ``SUPPORT_EXCEEDANCES`` effective windows beyond it — θ is the
conformal quantile of ``M``: the value at rank ⌈(n+1)(1−s)⌉ (for exchangeable windows the
next healthy window exceeds it with probability at most s). Below that, the data cannot say
and the limit is extrapolated from a generalised Pareto tail fitted to the top fifth of ``M``
(a Gaussian surprise has an exponential tail, shape 0; heavier tails fit a positive shape),
never below the Gaussian θ — the data can raise the limit where it cannot verify it, not
lower it — and flagged as not verified. κ = θ / θ_Gaussian says by how much. A tail needs
``MIN_TAIL_CLUSTERS`` effective clusters in its top fifth; with fewer the Gaussian limit
stands (for the drift index, the χ² with the AR(1) variance: "model").

**Effective windows.** Exceedances come in clusters; the precision of a tail share is set by
the number of clusters, not of windows: n_eff = n · (clusters / exceedances) beyond the 90 %
quantile of ``M`` (the runs estimator of the extremal index).

Where all three alarms are calibrated on the windows' own quantiles, their shares are then
widened together until the union of the alarms meets the stated rate on the calibration
windows (exceedances of the three coincide, so three thirds alarm less often than the whole).

**What the training supports**: the smallest rate each alarm's share of which has
``SUPPORT_EXCEEDANCES`` effective windows beyond it, 3 · 8 / n_eff for the least-sampled
alarm. Eight clusters hold a tail share within a factor of two nine times in ten (the
exceedance share of the 8th of n order statistics is Beta(8, n−7): its 5–95 % range is
0.50–1.64 of its mean). **The realised rate's interval** at the stated rate: the union alarm's
count on the calibration windows, as a binomial share of the effective windows (Jeffreys, 90 %).

Pure numpy/scipy; the residuals are in Hz, stamps in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge_modal.monitoring.alarms import ewma_scale, exceed_probability

#: Effective windows beyond a limit for the training to hold its share within a factor of
#: two, nine times in ten (module doc).
SUPPORT_EXCEEDANCES = 8
#: The quantile of ``M`` above which exceedance clusters are counted (runs estimator).
CLUSTER_QUANTILE = 0.9
#: The tail beyond this quantile of ``M`` is fitted when the windows cannot hold a share.
TAIL_QUANTILE = 0.8
#: Effective clusters in the fitted tail, at least (fewer: the Gaussian limit). A shape
#: fitted to fewer is noise: on 200 windows of Gaussian residuals the drift index's 10
#: clusters gave a limit 10× the χ² one.
MIN_TAIL_CLUSTERS = 20
#: Two-sided level of the realised rate's interval.
INTERVAL = 0.90
#: The three alarms, in the order their shares are given.
ALARMS = ("novelty", "per-mode", "drift")


@dataclass(frozen=True)
class AlarmCalibration:
    """One alarm's calibration.

    Attributes:
        alarm: "novelty", "per-mode" or "drift".
        share: its share of the stated rate per window (1).
        gaussian_q, q: per-window p-value threshold (under the Gaussian model) of the Gaussian
            limit and of the calibrated one: the window exceeds when its statistic's Gaussian
            p-value is below q (1).
        method: "empirical" (the calibration windows hold the share), "extrapolated" (a
            fitted tail, never below the Gaussian limit), or, too few windows to fit a
            tail, "gaussian" ("model" for the drift index: χ² with the AR(1) variance).
        kappa: θ / θ_Gaussian (1 for the Gaussian limit).
        effective_windows: n_eff of this alarm's statistic.
        supported_share: the smallest share the calibration windows hold (1; inf: none).
    """

    alarm: str
    share: float
    gaussian_q: float
    q: float
    method: str
    kappa: float
    effective_windows: float
    supported_share: float


@dataclass(frozen=True)
class Calibration:
    """How the limits were set, and what they can promise (module doc).

    Attributes:
        stated_rate_per_window: the user's rate (1).
        supported_rate_per_window: the smallest rate the calibration windows hold (1; 1
            itself: none below one alarm per window; inf: no calibration windows).
        rate_interval_per_window: 90 % interval of the realised rate at the stated one (1).
        windows: calibration windows (training cross-validation plus later training
            segments).
        lag1_correlation: ρ of the residuals from one window to the next (1).
        alarms: per alarm, in :data:`ALARMS` order.
        source: what the calibration windows are ("cross-validated training residuals", …;
            "none" when the baseline keeps none: Gaussian limits).
    """

    stated_rate_per_window: float
    supported_rate_per_window: float
    rate_interval_per_window: tuple[float, float]
    windows: int
    lag1_correlation: float
    alarms: tuple[AlarmCalibration, ...]
    source: str = "cross-validated training residuals"

    @property
    def supported(self) -> bool:
        """Whether the stated rate is at or above what the calibration windows hold."""
        return self.stated_rate_per_window >= self.supported_rate_per_window * (1 - 1e-9)

    def promise(self, period_s: float) -> str:
        """The one sentence the status, the CLI and the README use (``period_s``: the window
        period, s, to turn rates into days)."""
        def per(rate: float) -> str:
            if not math.isfinite(rate) or rate <= 0:
                return "never"
            days = period_s / rate / 86400.0
            return f"one per {days:.3g} days" if days >= 1 else \
                f"one per {days * 24:.3g} hours"
        lo, hi = self.rate_interval_per_window
        r, s = self.stated_rate_per_window, self.supported_rate_per_window
        held = (f"realised on the {self.windows} calibration windows: {lo:.2g}…{hi:.2g} per "
                f"window (90 %)")
        if self.source == "none":
            return (f"promise NOT verified: false alarms at most {per(r)} ({r:.2g} per window) "
                    "only if the residuals are Gaussian and independent; this baseline keeps no "
                    "calibration windows (fitted before calibration: fit it again)")
        if self.supported:
            return (f"promise: false alarms at most {per(r)} ({r:.2g} per window) on healthy "
                    f"windows like the training's; the training holds rates down to "
                    f"{s:.2g} per window; {held}")
        return (f"promise NOT verified: {per(r)} ({r:.2g} per window) is below what the "
                f"training holds ({s:.2g} per window, {per(s)}); limits extrapolated from "
                f"its tail; {held}")

    def to_dict(self) -> dict:
        """JSON-ready (``--json`` and the baseline's fit report)."""
        def num(v):
            return None if not math.isfinite(v) else float(v)
        return {"stated_rate_per_window": num(self.stated_rate_per_window),
                "supported_rate_per_window": num(self.supported_rate_per_window),
                "rate_interval_per_window": [num(v) for v in self.rate_interval_per_window],
                "supported": self.supported, "calibration_windows": self.windows,
                "lag1_correlation": num(self.lag1_correlation), "source": self.source,
                "alarms": [{"alarm": a.alarm, "share": num(a.share), "method": a.method,
                            "kappa": num(a.kappa), "gaussian_q": num(a.gaussian_q),
                            "q": num(a.q), "effective_windows": num(a.effective_windows),
                            "supported_share": num(a.supported_share)} for a in self.alarms]}


# --- the statistics --------------------------------------------------------------------
def lag1_correlation(t_s: np.ndarray, residual_hz: np.ndarray, sd_hz: np.ndarray,
                     period_s: float) -> float:
    """ρ: the residuals' correlation between consecutive windows (at most 1.5 periods apart),
    pooled over modes, each standardised and clipped at ±4 σ so that one outlier pair does
    not set it; clipped to 0…0.95 (1)."""
    z = np.clip(residual_hz / sd_hz, -4.0, 4.0)
    if z.shape[0] < 3:
        return 0.0
    close = np.diff(t_s) <= 1.5 * period_s
    a, b = z[:-1][close], z[1:][close]
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 10:
        return 0.0
    a, b = a[ok], b[ok]
    den = math.sqrt(float(np.sum(a * a) * np.sum(b * b)))
    return float(np.clip(np.sum(a * b) / den if den > 0 else 0.0, 0.0, 0.95))


#: Training windows further apart than this many window periods belong to separate sessions
#: (recordings): their conditions — the traffic mix, the sensors' mounting — need not match.
SESSION_GAP_PERIODS = 3.0
#: Windows a session needs for its mean to count.
SESSION_MIN_WINDOWS = 3


def between_sessions_variance(t_s: np.ndarray, residual_hz: np.ndarray, period_s: float
                              ) -> tuple[np.ndarray, int]:
    """Per mode, the variance of a session's mean residual beyond what its windows' own
    scatter explains (Hz², (modes,)), and the sessions it is taken from: sessions are runs of
    training windows split where consecutive ones are more than ``SESSION_GAP_PERIODS``
    periods apart; each mode's between-session variance is the spread of the session means
    (n − 1 dof) less the mean of (within-session variance / windows), floored at 0. Zeros
    with fewer than two sessions of ``SESSION_MIN_WINDOWS`` windows. A new recording sits off
    the baseline by such an offset in every one of its windows, which no averaging removes."""
    t = np.asarray(t_s, float)
    R = np.asarray(residual_hz, float)
    m = R.shape[1] if R.ndim == 2 else 0
    if R.ndim != 2 or R.shape[0] != t.size or t.size < 2 * SESSION_MIN_WINDOWS:
        return np.zeros(m), 0
    cut = np.flatnonzero(np.diff(t) > SESSION_GAP_PERIODS * period_s) + 1
    means, within = [], []
    for block in np.split(R, cut):
        n = np.sum(np.isfinite(block), axis=0)
        if np.min(n) < SESSION_MIN_WINDOWS:
            continue
        means.append(np.nanmean(block, axis=0))
        within.append(np.nanvar(block, axis=0, ddof=1) / n)
    if len(means) < 2:
        return np.zeros(m), len(means)
    spread = np.var(np.array(means), axis=0, ddof=1)
    return np.maximum(spread - np.mean(np.array(within), axis=0), 0.0), len(means)


def t2_surprise(t2: np.ndarray, p: np.ndarray, N: int) -> np.ndarray:
    """−ln of the Gaussian p-value of Hotelling's T² of a new window against N training
    windows (NaN where not defined: p < 1 or N ≤ p)."""
    from scipy import stats
    t2, p = np.asarray(t2, float), np.asarray(p, int)
    out = np.full(t2.shape, np.nan)
    ok = np.isfinite(t2) & (p >= 1) & (N > p)
    if ok.any():
        pp = p[ok]
        scale = pp * (N + 1) * (N - 1) / (N * (N - pp))
        out[ok] = -stats.f.logsf(t2[ok] / scale, pp, N - pp)
    return out


def z_surprise(z: np.ndarray, N: int) -> np.ndarray:
    """−ln of the two-sided Gaussian p-value of one mode's |z| (Student's t, N−1 dof, with
    the baseline's own error √(1 + 1/N))."""
    from scipy import stats
    z = np.asarray(z, float)
    out = np.full(z.shape, np.nan)
    ok = np.isfinite(z)
    out[ok] = -(math.log(2.0) + stats.t.logsf(np.abs(z[ok]) / math.sqrt(1 + 1 / N), N - 1))
    return np.maximum(out, 0.0)


def chi2_surprise(d: np.ndarray, p: np.ndarray) -> np.ndarray:
    """−ln of the χ²(p) p-value of the drift statistic (NaN where p < 1)."""
    from scipy import stats
    d, p = np.asarray(d, float), np.asarray(p, int)
    out = np.full(d.shape, np.nan)
    ok = np.isfinite(d) & (p >= 1)
    out[ok] = -stats.chi2.logsf(d[ok], p[ok])
    return out


def kth_largest_recent(s: np.ndarray, k: int, n: int) -> np.ndarray:
    """Per window, the k-th largest of the last n finite values up to it (NaN where the window
    itself has none; −inf while fewer than k are there): the window is in alarm under k-of-n
    persistence exactly when this exceeds the limit."""
    s = np.asarray(s, float)
    out = np.full(s.shape, np.nan)
    recent: list[float] = []
    for i, v in enumerate(s):
        if not math.isfinite(v):
            continue
        recent.append(float(v))
        del recent[:-n]
        out[i] = sorted(recent, reverse=True)[k - 1] if len(recent) >= k else -math.inf
    return out


def effective_windows(m_stat: np.ndarray) -> float:
    """n_eff of a statistic's exceedances: the windows that have it, times clusters per
    exceedance beyond its 90 % quantile (runs estimator; module doc)."""
    x = np.asarray(m_stat, float)
    have = np.isfinite(x) | (x == -np.inf)
    n = int(np.sum(have))
    v = x[have]
    if n < 10:
        return float(n)
    u = float(np.quantile(np.where(np.isfinite(v), v, -1e300), CLUSTER_QUANTILE))
    ex = v > u
    exceed = int(ex.sum())
    if exceed == 0:
        return float(n)
    clusters = int(ex[0]) + int(np.sum(ex[1:] & ~ex[:-1]))
    return n * clusters / exceed


def conformal_threshold(m_stat: np.ndarray, share: float) -> float:
    """The value at rank ⌈(n+1)(1 − share)⌉ of the finite-or-(−inf) values (inf when that
    rank is beyond n: the data cannot hold the share)."""
    v = np.sort(np.asarray(m_stat, float)[~np.isnan(m_stat)])
    n = v.size
    rank = math.ceil((n + 1) * (1.0 - share) - 1e-9)
    if n == 0 or rank > n:
        return math.inf
    return float(v[max(rank, 1) - 1])


# --- the calibration ---------------------------------------------------------------------
@dataclass(frozen=True)
class Scores:
    """The calibration windows' statistics, in time order.

    Attributes:
        m: per alarm (:data:`ALARMS`), the statistic ``M`` per window (NaN: not assessed).
        persistence: (k, n) per alarm.
        modes: the modes judged (the per-mode alarm's Gaussian share is split over them).
    """

    m: tuple[np.ndarray, np.ndarray, np.ndarray]
    persistence: tuple[tuple[int, int], ...]
    modes: int


def scores(baseline, residual_hz: np.ndarray, rho: float, k: int, n: int, lam: float
           ) -> Scores:
    """The three alarms' ``M`` series of residual rows (n, m) judged against ``baseline``
    (its Σ, its dof rule) with persistence k of n and EWMA weight ``lam`` (0: no drift)."""
    from scipy.signal import lfilter
    R = np.asarray(residual_hz, float)
    N = min(baseline.windows)
    sd = np.sqrt(np.diag(baseline.residual_cov))
    t2 = np.full(R.shape[0], np.nan)
    dof = np.zeros(R.shape[0], int)
    drift = np.full(R.shape[0], np.nan)
    ddof = np.zeros(R.shape[0], int)
    Z = None
    if lam > 0:
        Z = lfilter([lam], [1.0, -(1.0 - lam)], np.where(np.isfinite(R), R, 0.0), axis=0)
        Z = Z / math.sqrt(ewma_scale(lam, rho, N))
    # Rows share a handful of missing-mode patterns: one factorisation each.
    for pattern in {tuple(r) for r in np.isfinite(R)}:
        rows = np.all(np.isfinite(R) == np.array(pattern), axis=1)
        i = np.flatnonzero(rows)
        _, p = baseline.t2(np.where(np.array(pattern), R[i[0]], np.nan))
        if p >= 1:
            t2[i] = _t2_rows(baseline, R[i], np.array(pattern))
            dof[i] = p
    if Z is not None:
        # The drift index judges every row on its EWMA over all modes, as the monitor does.
        full = np.ones(R.shape[1], bool)
        _, pz = baseline.t2(np.ones(R.shape[1]))
        drift = _t2_rows(baseline, Z, full)
        ddof[:] = pz
        drift[~np.isfinite(R).any(axis=1)] = np.nan
    s_t2 = t2_surprise(t2, dof, N)
    m_t2 = kth_largest_recent(s_t2, k, n)
    zs = z_surprise(R / sd, N)
    m_modes = np.column_stack([kth_largest_recent(zs[:, j], k, n) for j in range(R.shape[1])])
    with np.errstate(all="ignore"):
        m_mode = np.where(np.isnan(m_modes).all(axis=1), np.nan,
                          np.nanmax(np.where(np.isnan(m_modes), -np.inf, m_modes), axis=1))
    m_drift = chi2_surprise(drift, ddof) if Z is not None else np.full(R.shape[0], np.nan)
    return Scores((m_t2, m_mode, m_drift), ((k, n), (k, n), (1, 1)), R.shape[1])


def _t2_rows(baseline, R: np.ndarray, present: np.ndarray) -> np.ndarray:
    """Hotelling T² of each row of R over the ``present`` columns (as Baseline.t2)."""
    S = baseline.residual_cov[np.ix_(present, present)]
    X = R[:, present]
    if baseline.model == "factor":
        p = int(present.sum()) - baseline.components.shape[1]
        if p < 1:
            return np.full(R.shape[0], np.nan)
        w, U = np.linalg.eigh(S)
        keep = np.argsort(w)[::-1][:p]
        proj = X @ U[:, keep]
        return np.sum(proj ** 2 / w[keep], axis=1)
    return np.einsum("ij,ij->i", X, np.linalg.solve(S, X.T).T)


def gaussian_theta(alarm: int, share: float, k: int, n: int, modes: int) -> float:
    """The Gaussian limit's θ (surprise) for one alarm's share: the per-window p-value from
    the binomial persistence rule (the per-mode share split over the modes)."""
    if not 0 < share < 1:
        return math.inf if share <= 0 else 0.0
    s = share / modes if alarm == 1 else share
    return -math.log(exceed_probability(s, k, n))


def calibrate(sc: Scores, stated_rate: float, rho: float, windows: int,
              source: str = "cross-validated training residuals") -> Calibration:
    """Limits for the stated rate per window from the calibration windows' scores (module
    doc), and what they promise."""
    share = stated_rate / 3.0
    out = []
    for a, (name, M, (k, n)) in enumerate(zip(ALARMS, sc.m, sc.persistence)):
        g = gaussian_theta(a, share, k, n, sc.modes)
        have = ~np.isnan(M)
        if not have.any():
            out.append(AlarmCalibration(name, share, math.exp(-g), math.exp(-g), "gaussian",
                                        1.0, 0.0, math.inf))
            continue
        neff = effective_windows(M)
        s_min = SUPPORT_EXCEEDANCES / neff if neff > 0 else math.inf
        if share >= s_min:
            theta = conformal_threshold(M, share)
            method, kappa = "empirical", theta / g if g > 0 else 1.0
        elif s_min < 1 and neff * (1 - TAIL_QUANTILE) >= MIN_TAIL_CLUSTERS:
            # Beyond what the windows hold: a generalised Pareto tail fitted to the top fifth,
            # never below the Gaussian limit (the data can only raise it).
            theta = max(g, tail_threshold(M, share))
            method, kappa = "extrapolated", theta / g if g > 0 else 1.0
        else:
            # Too few clusters to fit a tail: the Gaussian limit (for the drift index, the
            # χ² of an EWMA of AR(1) residuals: the model's).
            theta, kappa = g, 1.0
            method = "model" if name == "drift" else "gaussian"

        out.append(AlarmCalibration(name, share, math.exp(-g), math.exp(-theta), method,
                                    kappa, neff, s_min))
    live = [c for c in out if c.effective_windows > 0]
    if live and all(c.method == "empirical" for c in live):
        out = _joint(sc, out, stated_rate)
    # A rate per window is at most 1: a training that holds nothing below it says 1.
    supported = min(1.0, 3.0 * max((c.supported_share for c in live), default=math.inf))
    alarm, have_any = _union(sc, [-math.log(max(c.q, 1e-300)) for c in out])
    neff_all = min((c.effective_windows for c in live), default=0.0)
    lo, hi = rate_interval(int(alarm[have_any].sum()), int(have_any.sum()), neff_all)
    return Calibration(stated_rate, supported, (lo, hi), int(windows), rho, tuple(out),
                       source)


def _union(sc: Scores, thetas: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Per calibration window: in alarm by any alarm at these thresholds (surprise), and
    judged by any."""
    alarm = np.zeros(sc.m[0].shape, bool)
    have = np.zeros(alarm.shape, bool)
    for M, th in zip(sc.m, thetas):
        have |= ~np.isnan(M)
        alarm |= np.nan_to_num(M, nan=-np.inf) > th
    return alarm, have


def _union_rate(sc: Scores, thetas: list[float]) -> float:
    """The share of calibration windows in alarm by any alarm at these thresholds."""
    alarm, have = _union(sc, thetas)
    return float(alarm[have].mean()) if have.any() else 0.0


def _joint(sc: Scores, cals: list[AlarmCalibration], stated_rate: float
           ) -> list[AlarmCalibration]:
    """Where every alarm is calibrated on its own quantiles, the three shares are widened
    together (by one factor c in 1…3) until the *union* of the alarms, not the sum of their
    shares, meets the stated rate on the calibration windows: a window that trips one alarm
    tends to trip another, so three thirds alarm less often than the whole."""
    live = [i for i, c in enumerate(cals) if c.effective_windows > 0]

    def thetas(c: float) -> list[float]:
        th = [math.inf] * len(cals)
        for i in live:
            th[i] = conformal_threshold(sc.m[i], min(0.999, c * cals[i].share))
        return th
    lo, hi = 1.0, 3.0
    if _union_rate(sc, thetas(lo)) > stated_rate:
        return cals
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if _union_rate(sc, thetas(mid)) <= stated_rate:
            lo = mid
        else:
            hi = mid
    th = thetas(lo)
    out = list(cals)
    for i in live:
        c = cals[i]
        g = -math.log(c.gaussian_q) if c.gaussian_q > 0 else 1.0
        out[i] = AlarmCalibration(c.alarm, c.share, c.gaussian_q, math.exp(-th[i]),
                                  "empirical", th[i] / g if g > 0 else 1.0,
                                  c.effective_windows, c.supported_share)
    return out


def tail_threshold(m_stat: np.ndarray, share: float) -> float:
    """θ with P(M > θ) = ``share`` from a generalised Pareto tail fitted to the values above
    the 80 % quantile (probability-weighted moments, Hosking & Wallis 1987; the shape ξ kept
    in 0…0.5: 0 is the exponential tail a Gaussian surprise has, larger is heavier)."""
    v = np.asarray(m_stat, float)
    v = v[~np.isnan(v)]
    finite = v[np.isfinite(v)]
    if finite.size < 20:
        return math.inf
    u = float(np.quantile(finite, TAIL_QUANTILE))
    y = np.sort(finite[finite > u] - u)
    p_u = y.size / v.size
    if y.size < 5 or share >= p_u:
        return conformal_threshold(v, share)
    # a0 = E[y], a1 = E[y (1 − F(y))]; Hosking's shape k = a0 / (a0 − 2 a1) − 2 = −ξ.
    a0 = float(np.mean(y))
    a1 = a0 - float(np.sum(np.arange(y.size) / (y.size - 1) * y) / y.size)
    xi = float(np.clip(2.0 - a0 / (a0 - 2.0 * a1), 0.0, 0.5)) if a0 > 2 * a1 else 0.5
    sigma = a0 * (1.0 - xi)
    ratio = p_u / share
    return u + (sigma * math.log(ratio) if xi < 1e-6 else sigma / xi * (ratio ** xi - 1.0))


def rate_interval(alarms: int, windows: int, effective: float) -> tuple[float, float]:
    """Jeffreys interval (:data:`INTERVAL`) of a rate seen as ``alarms`` of ``windows``
    windows worth ``effective`` independent ones (1)."""
    from scipy import stats
    if windows <= 0 or effective <= 0:
        return (0.0, 1.0)
    n = min(float(effective), float(windows))
    x = alarms * n / windows
    tail = (1 - INTERVAL) / 2
    lo = 0.0 if alarms == 0 else float(stats.beta.ppf(tail, x + 0.5, n - x + 0.5))
    hi = 1.0 if alarms == windows else float(stats.beta.ppf(1 - tail, x + 0.5, n - x + 0.5))
    return (lo, hi)
