"""Where and how much: each span's EI change from the tracked frequency shifts, with its
uncertainty, and whether one span's loss explains the shift at all.

**Model.** Per window i and bare mode k, the log shift ``d_ik = ln(f̃_ik / f_ref,k)`` of the
traffic-compensated frequency against its reference (the baseline's expectation when a
baseline exists, else the bare model's frequency) is, to first order,

    d_i = S θ + e_i,      θ_s = ln(EI'_s / EI_s),      e_i ~ N(0, Σ_i)

with S the exact sensitivities ``∂ ln f / ∂ ln EI`` (``core.sensitivity``; ½ · each span's
share of the mode's strain energy). Logs keep the model linear further than ratios do (a
uniform EI change of −4 % moves every log frequency by exactly ½ ln 0.96); estimates are
reported as ``ΔEI/EI = e^θ − 1`` (%) with σ scaled by ``e^θ``.

**Evidence.** Windows are averaged per mode with exponential forgetting: a window ``a``
windows old weighs ``2^(−a / half_life_windows)``, so a change shows within about one
half-life and evidence from before it fades. The weighted mean shift ``d̄`` has covariance
``Σ w² / (Σ w)²`` times the per-window covariance (windows independent); modes are correlated
as the per-window covariance says.

**Estimate.** Bayesian least squares with a Gaussian prior θ ~ N(0, τ²I) (τ =
``prior_percent``, 10 %): ``θ̂ = (SᵀC⁻¹S + I/τ²)⁻¹ SᵀC⁻¹ d̄``, posterior covariance ``(SᵀC⁻¹S +
I/τ²)⁻¹``. The prior only matters where the modes cannot tell spans apart (a symmetric
bridge's outer spans move every mode alike): there it splits the change between them and says
so through their posterior correlation, rather than inventing a difference.

**Attribution.** For each single span s the best one-span fit ``θ_s`` and its χ²; the null (no
change) χ² is ``d̄ᵀC⁻¹d̄``. Then:

* *no change located* when no one-span fit improves on the null by more than ``z_call``² (a
  ``z_call``-σ change);
* *span s* (or *span s or span t…* when spans fit within 1 of the best χ² — indistinguishable by
  these modes) when the best one-span fit leaves a χ² within the 99 % quantile of χ²(m − 1);
* else *a pattern no single-span loss explains* (environment, ice, mis-identification, or
  several spans at once).

Everything is deterministic; time is the windows' stamps, passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from bridge_modal.errors import BridgeModalError

#: Spans whose posterior correlation is beyond this in magnitude are reported as hard to tell
#: apart.
INDISTINCT_CORRELATION = 0.9


@dataclass(frozen=True)
class Identifiability:
    """What these modes and this covariance can tell about the spans.

    Attributes:
        singular_values: of C^(−½) S, descending (1/relative change).
        condition: their ratio, largest / smallest (inf when a direction is unseen).
        correlation: posterior correlation of the span estimates, (spans, spans).
        indistinct: span pairs (0-based) whose estimates correlate beyond
            :data:`INDISTINCT_CORRELATION`.
    """

    singular_values: tuple[float, ...]
    condition: float
    correlation: np.ndarray
    indistinct: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class SpanEstimate:
    """The per-span estimate after a window.

    Attributes:
        end_s: the window's end stamp (s).
        change_percent: ΔEI/EI per span (%), (spans,).
        std_percent: its posterior standard deviation (%), (spans,).
        group_text: for spans these modes cannot tell apart, what they can: the change of the
            pair together (sum of the log changes, %) with its σ.
        z: change / std per span.
        attribution: "none", "span" or "pattern" (see the module doc).
        spans: the span(s) named (0-based; empty unless attribution is "span").
        text: one line for a reader.
        windows: windows that contributed (with any mode).
        effective_windows: (Σw)² / Σw² of the forgetting weights, the best-covered mode.
        identifiability: see :class:`Identifiability` (None before any evidence).
    """

    end_s: float
    change_percent: tuple[float, ...]
    std_percent: tuple[float, ...]
    z: tuple[float, ...]
    attribution: str
    spans: tuple[int, ...]
    text: str
    windows: int
    effective_windows: float
    identifiability: Identifiability | None = None
    group_text: str = ""


def identifiability(sensitivity: np.ndarray, covariance: np.ndarray,
                    prior_percent: float) -> Identifiability:
    """:class:`Identifiability` of ``sensitivity`` (modes × spans, relative) under the shift
    covariance ``covariance`` (modes × modes, relative²) and the prior (%)."""
    S = np.asarray(sensitivity, float)
    C = np.asarray(covariance, float)
    L = np.linalg.cholesky(C)
    A = np.linalg.solve(L, S)
    sv = np.linalg.svd(A, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 1e-12 * sv[0] else math.inf
    post = np.linalg.inv(A.T @ A + np.eye(S.shape[1]) / (prior_percent / 100.0) ** 2)
    sd = np.sqrt(np.diag(post))
    R = post / np.outer(sd, sd)
    pairs = tuple((i, j) for i in range(S.shape[1]) for j in range(i + 1, S.shape[1])
                  if abs(R[i, j]) > INDISTINCT_CORRELATION)
    return Identifiability(tuple(float(x) for x in sv), cond, R, pairs)


class SpanLocator:
    """Per-span EI change from windows of relative frequency shifts (see the module doc)."""

    def __init__(self, sensitivity: np.ndarray, *, half_life_windows: float = 36.0,
                 prior_percent: float = 10.0, z_call: float = 3.0):
        S = np.asarray(sensitivity, float)
        if S.ndim != 2 or S.shape[0] < 1 or S.shape[1] < 1 or not np.all(np.isfinite(S)):
            raise BridgeModalError(f"locator: sensitivity must be a finite (modes, spans) "
                                   f"array, got shape {S.shape}")
        for name, v in (("half_life_windows", half_life_windows),
                        ("prior_percent", prior_percent), ("z_call", z_call)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise BridgeModalError(f"locator: {name} must be > 0, got {v!r}")
        self.S = S
        self.half_life = float(half_life_windows)
        self.prior = float(prior_percent) / 100.0
        self.z_call = float(z_call)
        m = S.shape[0]
        self._decay = 2.0 ** (-1.0 / self.half_life)
        self._w = np.zeros(m)          # Σ w per mode
        self._wd = np.zeros(m)         # Σ w d per mode
        self._ww = np.zeros((m, m))    # Σ w² over the windows holding both modes
        self._cov = np.zeros((m, m))   # Σ w² ρ_kl σ_k σ_l over the same windows
        self.windows = 0

    def update(self, end_s: float, shift: Sequence[float], std: Sequence[float],
               correlation: np.ndarray | None = None) -> SpanEstimate:
        """Add one window: ``shift`` per mode (ln of measured over reference, NaN where the
        mode was not found), ``std`` its per-window standard deviation (same unit),
        ``correlation`` between modes (None: independent). Returns the estimate on the evidence
        so far."""
        d = np.asarray(shift, float)
        sd = np.asarray(std, float)
        m = self.S.shape[0]
        if d.shape != (m,) or sd.shape != (m,):
            raise BridgeModalError(f"locator: expected {m} shifts and stds, got {d.shape} and "
                                   f"{sd.shape}")
        ok = np.isfinite(d) & np.isfinite(sd) & (sd > 0)
        R = np.eye(m) if correlation is None else np.asarray(correlation, float)
        if R.shape != (m, m):
            raise BridgeModalError(f"locator: correlation must be ({m}, {m}), got {R.shape}")
        q = self._decay
        self._w *= q
        self._wd *= q
        self._ww *= q * q
        self._cov *= q * q
        if ok.any():
            self.windows += 1
            both = np.ix_(ok, ok)
            self._w[ok] += 1.0
            self._wd[ok] += d[ok]
            self._ww[both] += 1.0
            self._cov[both] += R[both] * np.outer(sd[ok], sd[ok])
        return self.estimate(end_s)

    def estimate(self, end_s: float) -> SpanEstimate:
        """The estimate on the evidence so far (see the module doc)."""
        spans = self.S.shape[1]
        have = self._w > 0
        if not have.any():
            nan = (math.nan,) * spans
            return SpanEstimate(end_s, nan, nan, nan, "none", (), "no evidence yet",
                                self.windows, 0.0)
        k = np.flatnonzero(have)
        dbar = self._wd[k] / self._w[k]
        # Cov(d̄_k, d̄_l) = Σ_i w_i² ρ_kl σ_ik σ_il / (W_k W_l)  (windows independent).
        C = self._cov[np.ix_(k, k)] / np.outer(self._w[k], self._w[k])
        C = (C + C.T) / 2 + np.diag(np.full(k.size, 1e-18))
        S = self.S[k]
        Ci = np.linalg.inv(C)
        F = S.T @ Ci @ S
        post = np.linalg.inv(F + np.eye(spans) / self.prior ** 2)
        theta = post @ (S.T @ Ci @ dbar)
        std = np.sqrt(np.diag(post))
        z = theta / std
        ident = identifiability(S, C, self.prior * 100.0)
        null = float(dbar @ Ci @ dbar)
        fits = []
        for s in range(spans):
            col = S[:, s]
            a = float(col @ Ci @ col)
            th = float(col @ Ci @ dbar) / a if a > 0 else 0.0
            r = dbar - col * th
            fits.append((float(r @ Ci @ r), th, s))
        best = min(fits)
        eff = float(np.max(self._w[k] ** 2 / np.diag(self._ww)[k]))
        from scipy import stats
        pct = np.expm1(theta) * 100
        pct_sd = np.exp(theta) * std * 100
        groups = []
        for i, j in ident.indistinct:
            v = post[i, i] + post[j, j] + 2 * post[i, j]
            groups.append(f"spans {i}+{j} together {np.expm1(theta[i] + theta[j]) * 100:+.2f} "
                          f"± {math.sqrt(max(v, 0.0)) * 100:.2f} %")
        group_text = "; ".join(groups)
        if null - best[0] <= self.z_call ** 2:
            j = int(np.argmax(np.abs(z)))
            kind, named = "none", ()
            text = (f"no change located (largest: span {j}, {pct[j]:+.2f} ± "
                    f"{pct_sd[j]:.2f} %)")
        elif k.size < 2 or best[0] <= stats.chi2.ppf(0.99, k.size - 1):
            named = tuple(s for c, _, s in sorted(fits) if c <= best[0] + 1.0)
            kind = "span"
            names = " or ".join(f"span {s}" for s in named)
            alike = " (indistinguishable by these modes)" if len(named) > 1 else ""
            each = ", ".join(f"{t:+.2f} ± {e:.2f}" for t, e in zip(pct, pct_sd))
            text = (f"{names}{alike}: EI {math.expm1(best[1]) * 100:+.2f} % as one span's "
                    f"change; per span {each} %")
        else:
            kind, named = "pattern", ()
            text = (f"a shift no single-span loss explains (χ² {best[0]:.1f} for the best "
                    f"span, {k.size - 1} dof): environment, ice, mis-identification or "
                    "several spans")
        if group_text:
            text += f" ({group_text})"
        return SpanEstimate(end_s, tuple(float(x) for x in pct), tuple(float(x) for x in pct_sd),
                            tuple(float(x) for x in z), kind, named, text, self.windows, eff,
                            ident, group_text)
