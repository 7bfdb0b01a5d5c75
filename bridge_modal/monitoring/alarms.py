"""Alarm limits at a stated false-alarm rate, and k-of-n persistence.

The user states a rate: one false alarm per ``false_alarm_days`` days. With a window every
``period_s`` seconds that is a rate per window ``r = period_s / (false_alarm_days · 86400)``.
It is shared by three alarms — the novelty index (Hotelling T² of one window's residual
vector), the per-mode limits (shared among the m modes, Bonferroni) and the drift index (a
multivariate EWMA of the residuals, below) — so by the union bound the healthy monitor is in
alarm in at most a fraction r of its windows.

A stiffness loss of a few per cent moves frequencies by less than one window's scatter
(OMA under traffic: 0.5–2 %), so one window cannot show it; the EWMA
``Z_i = λ r_i + (1 − λ) Z_{i−1}`` (Lowry et al., 1992) averages the last ~(2 − λ)/λ windows and
shows a persistent shift. In a stationary healthy state each Z is Gaussian with covariance
``λ/(2 − λ) Σ`` — plus ``Σ/N`` for the error of a baseline fitted on N windows, which every
residual shares and no averaging removes — so ``Z' Σ_Z⁻¹ Z`` with that ``Σ_Z`` is χ²(p) in
any one window, and the share of windows above the χ² quantile is the share of r given to it.
(Successive values are correlated: the alarms come in longer episodes, not more often.)
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from bridge_modal.errors import BridgeModalError

if TYPE_CHECKING:
    # (calibration imports this module: the type only, for the checker.)
    from bridge_modal.monitoring.calibration import Calibration

# scipy.stats and scipy.optimize are imported where they are used: ~30 MB of resident set that
# a monitor without a baseline never needs.

SECONDS_PER_DAY = 86400.0


def window_rate(period_s: float, false_alarm_days: float) -> float:
    """The stated false-alarm rate per window (1)."""
    if not (period_s > 0 and false_alarm_days > 0):
        raise BridgeModalError(f"false-alarm rate: needs a window period > 0 and "
                               f"false_alarm_days > 0, got {period_s!r}, {false_alarm_days!r}")
    return period_s / (false_alarm_days * SECONDS_PER_DAY)


def exceed_probability(rate: float, k: int, n: int) -> float:
    """The per-window exceedance probability q with P(Binomial(n, q) ≥ k) = ``rate``."""
    if not (1 <= k <= n):
        raise BridgeModalError(f"alarm persistence: needs 1 ≤ k ≤ n, got k={k!r}, n={n!r}")
    if not 0 < rate < 1:
        raise BridgeModalError(f"false-alarm rate per window: must be in (0, 1), got {rate!r} "
                               "(windows too far apart for the stated rate)")
    from scipy import optimize, stats
    f = lambda q: stats.binom.sf(k - 1, n, q) - rate  # noqa: E731
    return float(optimize.brentq(f, 1e-15, 1.0 - 1e-15, xtol=1e-18, rtol=1e-12))


@dataclass(frozen=True)
class Limits:
    """The limits of one baseline.

    Attributes:
        rate_per_window: the stated false-alarm rate per window (1).
        k, n: persistence (alarm when k of the last n windows exceed).
        q_t2, q_mode, q_drift: the window exceeds when the Gaussian p-value of its T², of
            one mode's z, or of its drift index is below this (1): the Gaussian limits'
            values, or the calibrated ones (:mod:`~bridge_modal.monitoring.calibration`).
        training_windows: N of the formulas (the fewest any mode had).
        calibration: how the q were set and what they promise (None: Gaussian, not
            calibrated).
    """

    rate_per_window: float
    k: int
    n: int
    q_t2: float
    q_mode: float
    training_windows: int
    q_drift: float = math.nan
    calibration: "Calibration | None" = None

    @property
    def lag1_correlation(self) -> float:
        """The calibration's lag-1 correlation of the windows (0 when not calibrated)."""
        return self.calibration.lag1_correlation if self.calibration is not None else 0.0

    @classmethod
    def of(cls, period_s: float, false_alarm_days: float, k: int, n: int, modes: int,
           training_windows: int) -> "Limits":
        """Limits for ``modes`` modes learnt from ``training_windows`` windows."""
        r = window_rate(period_s, false_alarm_days)
        share = r / 3.0
        q = exceed_probability(share, k, n)
        q_mode = exceed_probability(share / modes, k, n)
        return cls(r, k, n, q, q_mode, int(training_windows), share)

    def t2_limit(self, p: int) -> float:
        """The T² limit for p residuals (NaN when p is 0 or the training is too short)."""
        N = self.training_windows
        if p < 1 or N <= p:
            return math.nan
        from scipy import stats
        scale = p * (N + 1) * (N - 1) / (N * (N - p))
        return float(scale * stats.f.isf(self.q_t2, p, N - p))

    def ewma_limit(self, p: int, lam: float) -> float:
        """The drift index's limit for p residuals and EWMA weight ``lam`` (NaN: off)."""
        if p < 1 or not 0 < lam < 1:
            return math.nan
        from scipy import stats
        q = self.q_drift if math.isfinite(self.q_drift) else self.rate_per_window / 3.0
        return float(stats.chi2.isf(q, p))

    @property
    def z_limit(self) -> float:
        """The limit on |residual| / σ for one mode."""
        from scipy import stats
        N = self.training_windows
        return float(math.sqrt(1 + 1 / N) * stats.t.isf(self.q_mode / 2.0, N - 1))


def ewma_scale(lam: float, rho: float, training_windows: int) -> float:
    """Var(EWMA) / Σ for AR(1) residuals of lag-1 correlation ``rho`` (0: independent
    windows): ``λ/(2−λ) · (1+(1−λ)ρ)/(1−(1−λ)ρ)``, plus the baseline's own error, the mean of
    ``training_windows`` correlated windows: ``(1+ρ)/((1−ρ) N)``."""
    a = 1.0 - lam
    return lam / (2.0 - lam) * (1 + a * rho) / (1 - a * rho) + \
        (1 + rho) / ((1 - rho) * max(1, training_windows))


class Persistence:
    """k-of-n persistence of one alarm: the last n assessed windows' exceedances."""

    def __init__(self, k: int, n: int):
        self.k = k
        self._last: deque[bool] = deque(maxlen=n)

    def push(self, exceeded: bool) -> str:
        """One assessed window; the level: "ERROR" (k of the last n exceed), "WARN" (this one
        exceeds, not yet persistent) or "OK"."""
        self._last.append(bool(exceeded))
        if sum(self._last) >= self.k:
            return "ERROR"
        return "WARN" if exceeded else "OK"

    @property
    def count(self) -> int:
        """Exceedances among the last n windows."""
        return int(sum(self._last))

    def level(self) -> str:
        """The level of the last push without a new window."""
        if sum(self._last) >= self.k:
            return "ERROR"
        return "WARN" if self._last and self._last[-1] else "OK"




class Ewma:
    """The drift index's state: a multivariate EWMA of the residual vector (module doc)."""

    def __init__(self, m: int, lam: float, training_windows: int, rho: float = 0.0):
        self.lam = float(lam)
        self.z = np.zeros(m)
        self.scale = ewma_scale(self.lam, rho, training_windows)

    def reset(self) -> None:
        """Forget the running mean (a known intervention: maintenance, a new sensor)."""
        self.z[:] = 0.0

    def push(self, residual: np.ndarray) -> np.ndarray:
        """One window's residuals (Hz; NaN: mode missing — its average decays towards 0, i.e.
        no evidence). Returns Z / √(Σ_Z / Σ): the vector whose Hotelling T² under the
        residual covariance Σ is the drift statistic."""
        r = np.asarray(residual, float)
        self.z = (1.0 - self.lam) * self.z + self.lam * np.where(np.isfinite(r), r, 0.0)
        return self.z / np.sqrt(self.scale)
