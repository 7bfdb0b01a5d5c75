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
``Σ w² / (Σ w)²`` times the per-window covariance (windows independent; modes correlated as
the per-window covariance says), plus the reference's own: a baseline fitted on N windows is
off by Σ/N — by Σ/N·(1 + ρ)/(1 − ρ) when its training windows' residuals correlate from one to
the next by ρ (windows of one recording share its conditions) — an error every window shares
and no averaging removes.

**Estimate.** Bayesian least squares with a Gaussian prior θ ~ N(0, τ²I) (τ =
``prior_percent``, 10 %): ``θ̂ = (SᵀC⁻¹S + I/τ²)⁻¹ SᵀC⁻¹ d̄``, posterior covariance ``(SᵀC⁻¹S +
I/τ²)⁻¹`` — to first order. With the exact model (``core.sensitivity.SpanResponse``, what
:class:`SpanTracker` gives it) the fit then goes on by Gauss–Newton on ``d̄ = g(θ)``, g the
exact solver's log shifts, its Jacobian re-taken at each step, and so do the one-span fits
below: the first-order error grows as θ² and at a 4 % loss it is no longer small beside a
well-averaged shift's σ (the one-span call flipped to "pattern" there). The prior only
matters where the modes cannot tell spans apart (a symmetric bridge's outer spans move every
mode alike): there it splits the change between them and says so through their posterior
correlation, rather than inventing a difference.

**Attribution.** For each single span s the best one-span fit ``θ_s``, its χ² and its σ; the
null (no change) χ² is ``d̄ᵀC⁻¹d̄``. Whether anything is located is a test of the hypothesis
"one span changed, by θ_s ~ N(0, τ²), each span alike likely" against "nothing changed": its
Bayes factor, each span's by Laplace's approximation,

    ln B_s = ½ (χ²_null − χ²_s) − θ_s² / (2τ²) − ½ ln(1 + τ² / σ_s²),      B = mean_s B_s,

and a change is located when ``B ≥ 1 / false_call_probability`` (α, 0.001). The last term is
the price of precision: the better the evidence pins θ_s, the larger the shift it needs, which
is what makes the rule safe to apply at every window. For the linear model with the evidence
accumulating (no forgetting) and a known covariance, B is Robbins' mixture likelihood ratio, a
martingale under no change, so by Ville's inequality a healthy bridge is ever named anything
with probability at most α however many windows are looked at. A fixed z-threshold (``χ²_null −
χ²_s > 9``, as before) is a one-look test: looked at every window of a healthy hour and over
three spans, it made calls in 15 of 102 healthy twin hours (``docs/spans.md``). With
forgetting, B is no longer a martingale: old evidence fades and the bound holds per stretch of
about a half-life rather than for ever. Then:

* *span s* (or *span s or span t…* when spans fit within ``NAME_MARGIN_CHI2`` (4) of the best
  χ², a 2σ margin — indistinguishable by these modes) when ``B ≥ 1/α`` and the best one-span
  fit leaves a χ² within the 99 % quantile of χ²(m − 1);
* *a pattern no single-span loss explains* (environment, ice, mis-identification, a model
  whose shapes are off, or several spans at once) when the best one-span fit leaves more and
  either B or the Bayes factor of "every row shifted, each by N(0, τ²)" against nothing
  (:func:`any_change_log_bayes_factor`; it pays the price of precision in every row, so only
  a gross shift wins) reaches ``1/α``: a shift that no one span explains need not favour any;
* else *no change located*.

Everything is deterministic; time is the windows' stamps, passed in.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Sequence

import numpy as np
from numpy.typing import ArrayLike

from bridge_modal.errors import BridgeModalError
from bridge_modal.levels import Level

if TYPE_CHECKING:
    from bridge_modal.core.sensitivity import ShapeBasis
    from bridge_modal.monitoring.baseline import ShapeReference

#: Spans whose posterior correlation is beyond this in magnitude are reported as hard to tell
#: apart.
INDISTINCT_CORRELATION = 0.9
#: Gauss–Newton on the exact model: at most this many steps, done when a step moves every θ
#: by less than the tolerance (ln EI; 1e-6 is 0.0001 % of EI).
GN_ITERATIONS, GN_TOLERANCE = 8, 1e-6
#: A span is left out of the named ones only when its one-span fit is worse than the best by
#: more than this (χ²; 4 ≈ 2σ). With 1 (1σ), a 1 % loss of the middle span of the symmetric
#: bridge was named as the outer pair in 13 of 22 windows (bench/locator_study.py --loss 0.01):
#: a 2σ fluctuation of the baseline was enough to tip a 1σ rule.
NAME_MARGIN_CHI2 = 4.0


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
        one_span_percent, one_span_std_percent: the best one-span fit's EI change and σ (%;
            the size to read when the attribution is "span": the per-span fit spreads a
            change over spans the modes tell apart only weakly).
        log_bayes_factor: ln B, the evidence for "one span changed" against "nothing
            changed" (module doc; a change is located from ln(1/α) on).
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
    one_span_percent: float = math.nan
    one_span_std_percent: float = math.nan
    log_bayes_factor: float = math.nan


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


def log_bayes_factor(null_chi2: float, fits: Sequence[tuple[float, float, int, float]],
                     prior: float) -> float:
    """ln B of "one span changed, θ ~ N(0, ``prior``²) (ln EI), each span alike likely"
    against "nothing changed", from the null χ² and each span's one-span fit (χ², θ, span,
    σ of θ): per span by Laplace's approximation (exact for the linear model to first order
    in 1/(τ²a)), then the mean of the spans' factors (module doc)."""
    terms = []
    for chi2, theta, _, sd in fits:
        if not (math.isfinite(chi2) and math.isfinite(sd) and sd > 0):
            continue
        terms.append(0.5 * (null_chi2 - chi2) - theta ** 2 / (2 * prior ** 2)
                     - 0.5 * math.log1p((prior / sd) ** 2))
    if not terms:
        return -math.inf
    top = max(terms)
    return top + math.log(sum(math.exp(t - top) for t in terms) / len(fits))


def any_change_log_bayes_factor(dbar: np.ndarray, covariance: np.ndarray,
                                prior: float) -> float:
    """ln B of "every observation row shifted, each by N(0, ``prior``²) (ln, coordinates)"
    against "nothing changed", for the mean shift ``dbar`` with covariance ``covariance``
    (exact for Gaussians): Σ_i ½ y_i² τ²/(λ_i(λ_i + τ²)) − ½ ln(1 + τ²/λ_i) over the
    eigenpairs (λ_i, u_i) of the covariance, y = Uᵀ d̄. The alternative of a shift no single
    span explains: it pays the price of precision in every row, so only a gross one wins."""
    lam, U = np.linalg.eigh((covariance + covariance.T) / 2)
    lam = np.maximum(lam, 1e-300)
    y = U.T @ dbar
    t2 = prior ** 2
    return float(np.sum(0.5 * y ** 2 * t2 / (lam * (lam + t2)) - 0.5 * np.log1p(t2 / lam)))


def chi2_99(dof: int) -> float:
    """The 99 % quantile of χ²(dof), Wilson–Hilferty (within 1 % for dof ≥ 1; no scipy, so
    that a monitor without a change to locate does not load scipy.stats)."""
    c = 2.0 / (9.0 * dof)
    return dof * (1.0 - c + 2.326348 * math.sqrt(c)) ** 3


class SpanLocator:
    """Per-span EI change from windows of relative frequency shifts (see the module doc)."""

    def __init__(self, sensitivity: np.ndarray, *, half_life_windows: float = 36.0,
                 prior_percent: float = 10.0, false_call_probability: float = 0.001,
                 response=None):
        S = np.asarray(sensitivity, float)
        if S.ndim != 2 or S.shape[0] < 1 or S.shape[1] < 1 or not np.all(np.isfinite(S)):
            raise BridgeModalError(f"locator: sensitivity must be a finite (modes, spans) "
                                   f"array, got shape {S.shape}")
        for name, v in (("half_life_windows", half_life_windows),
                        ("prior_percent", prior_percent)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise BridgeModalError(f"locator: {name} must be > 0, got {v!r}")
        a = false_call_probability
        if not (isinstance(a, (int, float)) and 0 < a < 1):
            raise BridgeModalError(f"locator: false_call_probability must be in (0, 1), "
                                   f"got {a!r}")
        self.S = S
        #: The exact model beyond first order (``core.sensitivity.SpanResponse``: θ → (g, J)),
        #: or None (the linear model d = S θ).
        self.response = response
        #: Why the exact model was not used for the last estimate ("" when it was, or none).
        self.response_problem = ""
        self.half_life = float(half_life_windows)
        self.prior = float(prior_percent) / 100.0
        #: ln(1/α): the log Bayes factor from which a change is located.
        self.call_log_odds = math.log(1.0 / a)
        m = S.shape[0]
        self._decay = 2.0 ** (-1.0 / self.half_life)
        self._w = np.zeros(m)          # Σ w per mode
        self._wd = np.zeros(m)         # Σ w d per mode
        self._ww = np.zeros((m, m))    # Σ w² over the windows holding both modes
        self._cov = np.zeros((m, m))   # Σ w² ρ_kl σ_k σ_l over the same windows
        self._ref = np.zeros((m, m))   # the reference's own covariance (a fitted baseline)
        self.windows = 0

    def update(self, end_s: float, shift: ArrayLike, std: ArrayLike,
               correlation: np.ndarray | None = None,
               reference_cov: np.ndarray | None = None) -> SpanEstimate:
        """Add one window: ``shift`` per mode (ln of measured over reference, NaN where the
        mode was not found), ``std`` its per-window standard deviation (same unit),
        ``correlation`` between modes (None: independent), ``reference_cov`` the covariance
        of the reference itself (a baseline fitted on N windows: its Σ/N, which every window
        shares and no averaging removes; None: exact). Returns the estimate on the evidence so
        far."""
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
        if reference_cov is not None:
            self._ref = np.asarray(reference_cov, float)
        if ok.any():
            self.windows += 1
            both = np.ix_(ok, ok)
            self._w[ok] += 1.0
            self._wd[ok] += d[ok]
            self._ww[both] += 1.0
            self._cov[both] += R[both] * np.outer(sd[ok], sd[ok])
        return self.estimate(end_s)

    def extend(self, sensitivity: np.ndarray, response=None) -> None:
        """Add observation rows with no evidence yet: their sensitivities (rows, spans) and
        the exact model over every row now (``response``; None: the linear model). Shapes
        join the frequencies this way once a window says where the sensors stand."""
        extra = np.asarray(sensitivity, float)
        spans = self.S.shape[1]
        if extra.ndim != 2 or extra.shape[1] != spans or not np.all(np.isfinite(extra)):
            raise BridgeModalError(f"locator: extra sensitivity must be a finite (rows, "
                                   f"{spans}) array, got shape {extra.shape}")
        n = extra.shape[0]
        self.S = np.vstack([self.S, extra])
        self._w = np.concatenate([self._w, np.zeros(n)])
        self._wd = np.concatenate([self._wd, np.zeros(n)])
        for name in ("_ww", "_cov", "_ref"):
            a = getattr(self, name)
            setattr(self, name, np.pad(a, ((0, n), (0, n))))
        self.response = response

    def evidence(self) -> np.ndarray:
        """Per observation row, whether any window brought it (bool)."""
        return self._w > 0

    def _model(self, k: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The modelled log shift of modes ``k`` at ``theta`` and its Jacobian: exact with a
        response, else S θ and S."""
        if self.response is None:
            return self.S[k] @ theta, self.S[k]
        g, J = self.response(theta)
        return g[k], J[k]

    def _fit(self, k: np.ndarray, dbar: np.ndarray, Ci: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The posterior mean θ, its covariance and the Jacobian there: linear least squares
        with the prior, then — with an exact response — Gauss–Newton on it from there (the
        linear model's error grows as θ², and at a 4 % loss it is no longer small beside a
        well-averaged shift's σ)."""
        spans = self.S.shape[1]
        P = np.eye(spans) / self.prior ** 2
        S = self.S[k]
        post = np.linalg.inv(S.T @ Ci @ S + P)
        theta = post @ (S.T @ Ci @ dbar)
        if self.response is None:
            return theta, post, S
        self.response_problem = ""
        try:
            for _ in range(GN_ITERATIONS):
                g, J = self._model(k, theta)
                post = np.linalg.inv(J.T @ Ci @ J + P)
                step = post @ (J.T @ Ci @ (dbar - g) - P @ theta)
                theta = theta + step
                if np.max(np.abs(step)) < GN_TOLERANCE:
                    break
            g, J = self._model(k, theta)
            return theta, np.linalg.inv(J.T @ Ci @ J + P), J
        except BridgeModalError as exc:
            self.response_problem = f"linear model used: {exc}"
            post = np.linalg.inv(S.T @ Ci @ S + P)
            return post @ (S.T @ Ci @ dbar), post, S

    def _one_span(self, s: int, k: np.ndarray, dbar: np.ndarray, Ci: np.ndarray
                  ) -> tuple[float, float, int, float]:
        """The best fit with span ``s`` alone changed: (χ², θ_s, s, σ of θ_s) — Gauss–Newton
        along that span with an exact response, linear least squares without."""
        col = self.S[k, s]
        a = float(col @ Ci @ col)
        if a <= 0:
            return float(dbar @ Ci @ dbar), 0.0, s, math.inf
        th = float(col @ Ci @ dbar) / a
        r = dbar - col * th
        if self.response is not None and not self.response_problem:
            try:
                th, r, a = self._along(s, k, dbar, Ci, th)
            except BridgeModalError as exc:
                self.response_problem = f"linear model used: {exc}"
        return float(r @ Ci @ r), th, s, 1.0 / math.sqrt(a)

    def _along(self, s: int, k: np.ndarray, dbar: np.ndarray, Ci: np.ndarray, th: float
               ) -> tuple[float, np.ndarray, float]:
        """Gauss–Newton along span ``s`` from ``th``: θ_s, the residual, jᵀC⁻¹j there."""
        e = np.zeros(self.S.shape[1])
        for _ in range(GN_ITERATIONS):
            e[s] = th
            g, J = self._model(k, e)
            col = J[:, s]
            step = float(col @ Ci @ (dbar - g)) / float(col @ Ci @ col)
            th += step
            if abs(step) < GN_TOLERANCE:
                break
        e[s] = th
        g, J = self._model(k, e)
        return th, dbar - g, float(J[:, s] @ Ci @ J[:, s])

    def located(self, null_chi2: float, fits: list[tuple[float, float, int, float]]
                ) -> tuple[bool, float]:
        """Whether a change is located on this evidence, and ln B (module doc): the null χ²
        and each span's one-span fit (χ², θ, span, σ of θ)."""
        lbf = log_bayes_factor(null_chi2, fits, self.prior)
        return lbf >= self.call_log_odds, lbf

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
        C = self._cov[np.ix_(k, k)] / np.outer(self._w[k], self._w[k]) \
            + self._ref[np.ix_(k, k)]
        C = (C + C.T) / 2 + np.diag(np.full(k.size, 1e-18))
        Ci = np.linalg.inv(C)
        theta, post, S = self._fit(k, dbar, Ci)
        std = np.sqrt(np.diag(post))
        z = theta / std
        ident = identifiability(S, C, self.prior * 100.0)
        null = float(dbar @ Ci @ dbar)
        fits = [self._one_span(s, k, dbar, Ci) for s in range(spans)]
        best = min(fits)
        eff = float(np.max(self._w[k] ** 2 / np.diag(self._ww)[k]))
        pct = np.expm1(theta) * 100
        pct_sd = np.exp(theta) * std * 100
        groups = []
        for i, j in ident.indistinct:
            v = post[i, i] + post[j, j] + 2 * post[i, j]
            groups.append(f"spans {i}+{j} together {np.expm1(theta[i] + theta[j]) * 100:+.2f} "
                          f"± {math.sqrt(max(v, 0.0)) * 100:.2f} %")
        group_text = "; ".join(groups)
        named: tuple[int, ...]
        located, lbf = self.located(null, fits)
        fits_one = k.size < 2 or best[0] <= chi2_99(k.size - 1)
        lbf_any = any_change_log_bayes_factor(dbar, C, self.prior) if not fits_one else \
            -math.inf
        if not (located or lbf_any >= self.call_log_odds):
            j = int(np.argmax(np.abs(z)))
            kind, named = "none", ()
            text = (f"no change located (largest: span {j}, {pct[j]:+.2f} ± "
                    f"{pct_sd[j]:.2f} %; ln B {lbf:.1f} of {self.call_log_odds:.1f} needed)")
        elif fits_one:
            named = tuple(f[2] for f in sorted(fits) if f[0] <= best[0] + NAME_MARGIN_CHI2)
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
                            ident, group_text, math.expm1(best[1]) * 100,
                            math.exp(best[1]) * best[3] * 100, lbf)


#: Windows of a mode before its scatter (and so its weight) is known, without a baseline.
SCATTER_WINDOWS = 3
#: The same for a shape coordinate. Shapes bring three rows per mode at four sensors, and a
#: scatter learnt from two or three differences is as often half the truth as not: on the
#: shipped healthy twin bag 3 windows gave χ² 136 for 19 dof — a "pattern" on a healthy
#: bridge. From seven differences it is within about ±40 %.
SHAPE_SCATTER_WINDOWS = 8
#: How well the healthy model's shapes at the sensors stand for the identified ones (shape
#: coordinates, 1): a healthy hour of empty-deck shapes under flowing traffic sat up to 0.2 %
#: off the model in its mean (SSI's own bias), an error every window shares and no averaging
#: removes. Without it a 2 % loss of an outer span, well fitted by one span, drifted into
#: "pattern" after an hour (χ² 32 for 15 dof, the shapes' rows 23.5 of it).
SHAPE_REFERENCE_STD = 2e-3
#: The most recent shifts per mode that the learnt scatter is taken from.
SCATTER_HISTORY = 500
#: A window starting less than this before the last one's end does not overlap it (s): stamps
#: round-trip through integer ns and float s (a history read back), which moves them by ulps.
OVERLAP_SLACK_S = 1e-6
#: A call stands when made in this many of the last CALL_WINDOWS windows used.
CALL_PERSISTENCE, CALL_WINDOWS = 2, 3


def bare_shape_basis(bridge, modes: int, positions_m: Sequence[float]) -> ShapeBasis:
    """The coordinates the locator reads shapes in: ``core.sensitivity.ShapeBasis`` of the
    bare model's lowest ``modes`` shapes at the sensors ``positions_m`` (m)."""
    from bridge_modal.core.model import Scenario
    from bridge_modal.core.results import deflections_at
    from bridge_modal.core.sensitivity import SHAPE_SAMPLES, ShapeBasis
    from bridge_modal.solver import solve
    bare = solve(Scenario(bridge), modes=modes, n_samples=SHAPE_SAMPLES).modes
    return ShapeBasis.of(deflections_at(bare[:modes], positions_m), positions_m)


#: Healthy windows with shapes a shape reference needs (per coordinate).
SHAPE_REFERENCE_MIN_WINDOWS = 12


def fit_shape_reference(bridge, modes: int, t_s: ArrayLike,
                        shapes: Sequence[np.ndarray | None],
                        positions_m: Sequence[Sequence[float]], period_s: float
                        ) -> ShapeReference | None:
    """The healthy shape reference (``monitoring.baseline.ShapeReference``) from training
    windows: per window ``t_s`` (s) its identified shapes at the sensors, (sensors, modes) or
    None, at ``positions_m`` (m). The sensors most windows share are taken (windows elsewhere
    are left out); per coordinate of the locator's basis there, the median over the windows
    and its σ (1.2533 × the robust scatter over √n, plus the spread of the training sessions'
    medians beyond what that explains: ``calibration.between_sessions_variance``). None when
    no sensors have shapes in :data:`SHAPE_REFERENCE_MIN_WINDOWS` windows."""
    from collections import Counter
    from bridge_modal.monitoring.baseline import ShapeReference
    from bridge_modal.monitoring.calibration import between_sessions_variance
    t = np.asarray(t_s, float)
    have = [i for i, sh in enumerate(shapes) if sh is not None and len(positions_m[i]) >= 2]
    if not have:
        return None
    pos = Counter(tuple(float(x) for x in positions_m[i]) for i in have).most_common(1)[0][0]
    use = [i for i in have if tuple(float(x) for x in positions_m[i]) == pos]
    if len(use) < SHAPE_REFERENCE_MIN_WINDOWS:
        return None
    basis = bare_shape_basis(bridge, modes, pos)
    c = len(pos)
    R = np.array([basis.coordinates(_columns(np.asarray(shapes[i], float), c, modes))
                  for i in use])
    n = np.sum(np.isfinite(R), axis=0)
    enough = n >= SHAPE_REFERENCE_MIN_WINDOWS
    with np.errstate(all="ignore"):
        med = np.where(enough, np.nanmedian(np.where(enough, R, 0.0), axis=0), np.nan)
        scatter = 1.4826 * np.nanmedian(np.abs(R - med), axis=0)
    var = (1.2533 * scatter) ** 2 / np.maximum(n, 1)
    var_b, _ = between_sessions_variance(t[use], np.where(enough, R - med, np.nan), period_s)
    std = np.where(enough, np.sqrt(var + np.nan_to_num(var_b)), np.nan)
    # A coordinate the windows hold exactly (a scatter of 0) would weigh without bound.
    std = np.where(enough, np.maximum(std, 1e-6), np.nan)
    return ShapeReference(pos, modes, med, std, tuple(int(x) for x in n))


def _columns(a: np.ndarray, c: int, modes: int) -> np.ndarray:
    """``a`` (sensors, ≥ modes or fewer) as (c, modes), NaN columns where a mode is not."""
    out = np.full((c, modes), np.nan)
    k = min(modes, a.shape[1])
    out[:, :k] = a[:c, :k]
    return out


def robust_scatter(history: Sequence[float], min_windows: int = SCATTER_WINDOWS) -> float:
    """A mode's per-window scatter from its shifts so far: the robust spread (1.4826 × median
    absolute value) of successive differences, ÷ √2 — a step (a change) is one outlier among
    the differences, so it does not inflate the spread as a plain standard deviation would.
    NaN before ``min_windows`` windows."""
    if len(history) < min_windows:
        return math.nan
    diffs = np.abs(np.diff(np.asarray(history, float)))
    return float(1.4826 * np.median(diffs) / math.sqrt(2.0))


class SpanTracker:
    """The locator fed window by window as the monitor judges them — one for the node and
    the offline monitor.

    Reference per mode: the baseline's expectation for the window when the monitor judges
    against a baseline (its residual covariance gives each mode's per-window scatter and the
    modes' correlation), else the bare model's frequency — then the model's own error reads as
    a change (the status says which), and each mode's scatter is learnt from the windows
    (:func:`robust_scatter`). Shifts are ln(compensated / reference).

    A window that overlaps the last one used is skipped: the two share data, so their errors
    correlate and counting both would claim more evidence than there is (and make successive
    differences, hence the learnt scatter, too small).

    A call (a span named, or a pattern) is reported only once the same call was made in
    ``CALL_PERSISTENCE`` of the last ``CALL_WINDOWS`` windows used, as the alarms persist: one
    window's call on a healthy bridge stays a candidate ("no change located; candidate: …")."""

    def __init__(self, bridge, modes: int, *, half_life_windows: float = 36.0,
                 false_call_probability: float = 0.001):
        from bridge_modal.core.model import Scenario
        from bridge_modal.core.sensitivity import SpanResponse
        self.bridge, self.modes = bridge, modes
        self.problem = ""
        self.locator: SpanLocator | None = None
        try:
            response = SpanResponse(Scenario(bridge), modes)
            # The sensitivities are the exact model's Jacobian at no change (solved once,
            # and kept by the response for the first fit).
            self.locator = SpanLocator(response.at_rest()[1], half_life_windows=half_life_windows,
                                       false_call_probability=false_call_probability,
                                       response=response)
        except BridgeModalError as exc:
            self.problem = f"spans not located: {exc}"
        # Per observation row (modes, then shape coordinates). Bounded: a node runs for
        # years, and the spread is re-taken each window.
        self._history: list[deque[float]] = [deque(maxlen=SCATTER_HISTORY)
                                             for _ in range(modes)]
        self.against = "the bare model"
        self.last: SpanEstimate | None = None
        self._last_end = -math.inf
        self.skipped = 0
        self._calls: deque = deque(maxlen=CALL_WINDOWS)
        self._cal: tuple[object, tuple[float, np.ndarray, int]] | None = None
        #: Per mode, the between-recording σ the last window's reference carried (%).
        self.between_percent = np.zeros(modes)
        #: The shape coordinates at the sensors, once a window brought shapes (None before).
        self.basis: ShapeBasis | None = None
        self.shape_problem = ""
        self.shape_note = ""
        #: What the last window's shapes were judged against, in words.
        self.shapes_against = "the model"

    def window(self, start_s: float, end_s: float, compensated_hz: ArrayLike,
               bare_hz: ArrayLike, baseline=None,
               expected_hz: ArrayLike | None = None, shapes: np.ndarray | None = None,
               positions_m: Sequence[float] = ()) -> SpanEstimate | None:
        """One judged window [start_s, end_s] (stamps s; per bare mode 1…modes the compensated
        and bare frequency, Hz, NaN where not found); ``baseline`` and its ``expected_hz`` for
        the window when the monitor judges against one; ``shapes``, the identified bare
        modes' shapes at sensors standing at ``positions_m`` (m), (sensors, modes), a column
        of NaN where a mode was not found (None: no shapes, e.g. a window identified with
        vehicles on the deck, whose shapes are not the bare bridge's). The estimate (the last
        one when this window overlaps the last used), or None (no locator)."""
        if self.locator is None:
            return None
        if start_s < self._last_end - OVERLAP_SLACK_S:
            self.skipped += 1
            return self.last
        self._last_end = end_s
        m = self.modes
        comp = np.asarray(compensated_hz, float)[:m]
        if baseline is not None and expected_hz is not None:
            self.against = "the baseline"
            d, std, corr, ref_cov = self._against_baseline(comp, baseline, expected_hz)
        else:
            ref = np.asarray(bare_hz, float)[:m]
            corr, ref_cov = np.eye(m), np.zeros((m, m))
            with np.errstate(invalid="ignore", divide="ignore"):
                d = np.log(comp / ref)
            std = self._learnt(d, 0)
        rows = self._shape_rows(shapes, positions_m)
        if rows is not None:
            n = rows.size
            # Shapes against the baseline's healthy shapes where it has them at these sensors,
            # known to their σ; else against the healthy model at r = 0 (a uniform EI change,
            # as temperature makes, leaves them unchanged), known to SHAPE_REFERENCE_STD.
            # Their scatter is learnt, rows independent.
            sref = self._shape_reference(baseline if expected_hz is not None else None)
            if sref is not None:
                with np.errstate(invalid="ignore"):
                    rows = rows - sref.mean
                ref_var = np.nan_to_num(sref.std ** 2, nan=SHAPE_REFERENCE_STD ** 2)
            else:
                ref_var = np.full(n, SHAPE_REFERENCE_STD ** 2)
            d, std = np.concatenate([d, rows]), np.concatenate([std, self._learnt(rows, m,
                                                                        SHAPE_SCATTER_WINDOWS)])
            corr = np.block([[corr, np.zeros((m, n))], [np.zeros((n, m)), np.eye(n)]])
            ref_cov = np.block([[ref_cov, np.zeros((m, n))],
                                [np.zeros((n, m)), np.diag(ref_var)]])
        raw = self.locator.update(end_s, d, std, corr, ref_cov)
        call = (raw.attribution, raw.spans)
        self._calls.append(call)
        if raw.attribution != "none" and sum(c == call for c in self._calls) < CALL_PERSISTENCE:
            raw = replace(raw, attribution="none", spans=(),
                          text=f"no change located yet; candidate: {raw.text} (in "
                               f"{sum(c == call for c in self._calls)} of the last "
                               f"{len(self._calls)} windows; {CALL_PERSISTENCE} needed)")
        self.last = raw
        return self.last

    def _shape_reference(self, baseline) -> ShapeReference | None:
        """The judging baseline's shape reference when it stands at the locator's sensors for
        its modes (None otherwise: shapes against the model); what was used goes into
        :attr:`shapes_against`."""
        sref = getattr(baseline, "shape_reference", None)
        if sref is None or self.basis is None:
            self.shapes_against = "the model"
            return None
        if tuple(sref.positions_m) != self.basis.positions_m or sref.modes != self.modes:
            self.shapes_against = (f"the model (the baseline's shape reference is at "
                                   f"{list(sref.positions_m)} m for {sref.modes} modes)")
            return None
        self.shapes_against = f"the baseline's healthy shapes ({max(sref.windows)} windows)"
        return sref

    def _learnt(self, d: np.ndarray, first: int, min_windows: int = SCATTER_WINDOWS
                ) -> np.ndarray:
        """Per row of ``d`` (rows ``first``…), the scatter learnt from its shifts so far
        (:func:`robust_scatter` after ``min_windows``), this window's added; NaN where not
        yet known."""
        while len(self._history) < first + d.size:
            self._history.append(deque(maxlen=SCATTER_HISTORY))
        std = np.full(d.size, np.nan)
        for k in np.flatnonzero(np.isfinite(d)):
            self._history[first + k].append(float(d[k]))
            std[k] = robust_scatter(self._history[first + k], min_windows)
        return std

    def _against_baseline(self, comp: np.ndarray, baseline, expected_hz: ArrayLike
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Log shifts against the baseline's expectation, their per-window σ, the modes'
        correlation and the baseline's own covariance (all relative)."""
        m = self.modes
        ref = np.asarray(expected_hz, float)[:m]
        cov = np.zeros((m, m))
        sel = [j for j, k in enumerate(baseline.modes) if k <= m]
        idx = [baseline.modes[j] - 1 for j in sel]
        cov[np.ix_(idx, idx)] = np.asarray(baseline.residual_cov)[np.ix_(sel, sel)]
        sd = np.sqrt(np.diag(cov))
        corr = np.eye(m)
        ok = sd > 0
        corr[np.ix_(ok, ok)] = cov[np.ix_(ok, ok)] / np.outer(sd[ok], sd[ok])
        # The baseline's own error: Σ/N for independent training windows; correlated ones
        # (consecutive windows of one recording share its conditions) are worth fewer,
        # N·(1 − ρ)/(1 + ρ) for AR(1) residuals with lag-1 correlation ρ.
        rho, var_b, sessions = self._calibration(baseline)
        n = np.ones(m)
        n[idx] = [max(1.0, baseline.windows[j] * (1 - rho) / (1 + rho)) for j in sel]
        # The windows judged share conditions as the training's did: their errors run on
        # from one to the next alike, so the mean of many is worth fewer — the per-window σ
        # is scaled by √((1 + ρ)/(1 − ρ)), the AR(1) factor of a long mean's variance.
        stretch = math.sqrt((1 + rho) / (1 - rho))
        # Recordings sit off one another by more than their windows' scatter says (the
        # training's sessions show by how much): a new one's offset is shared by all its
        # windows, and the baseline's mean carries 1/sessions of it too.
        between = np.zeros(m)
        if sessions >= 2:
            between[idx] = var_b[sel] * (1.0 + 1.0 / sessions)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.between_percent = np.sqrt(between) / ref * 100
            d = np.log(comp / ref)
            std = np.where(ok, sd / ref, np.nan) * stretch
            rel = np.where(np.isfinite(ref), ref, 1.0)
            ref_cov = np.nan_to_num((cov / np.sqrt(np.outer(n, n)) + np.diag(between))
                                    / np.outer(rel, rel))
        return d, std, corr, ref_cov

    def _shape_rows(self, shapes: np.ndarray | None, positions_m: Sequence[float]
                    ) -> np.ndarray | None:
        """This window's shape coordinates (NaN rows where none), or None while the locator
        has no shape rows and this window brings none. The first window with shapes at two
        sensors or more adds the rows (``ShapeBasis`` at its sensors); a window whose
        sensors stand elsewhere contributes no shapes (said in the status)."""
        assert self.locator is not None
        have = shapes is not None and len(positions_m) >= 2
        if self.basis is None:
            if not have or self.shape_problem:
                return None
            try:
                self._add_shapes(tuple(float(x) for x in positions_m))
            except BridgeModalError as exc:
                self.shape_problem = f"shapes not used: {exc}"
                return None
        assert self.basis is not None
        if not have or tuple(float(x) for x in positions_m) != self.basis.positions_m:
            if have:
                self.shape_note = (f"a window's sensors at {list(positions_m)} m, not "
                                   f"{list(self.basis.positions_m)} m: its shapes left out")
            return np.full(self.basis.rows, np.nan)
        return self.basis.coordinates(np.asarray(shapes, float))

    def _add_shapes(self, positions_m: tuple[float, ...]) -> None:
        """The shape rows at sensors ``positions_m``: the basis of the healthy model's shapes
        there, their exact sensitivities and the exact model over every row."""
        from bridge_modal.core.model import Scenario
        from bridge_modal.core.sensitivity import SpanResponse
        assert self.locator is not None
        basis = bare_shape_basis(self.bridge, self.modes, positions_m)
        response = SpanResponse(Scenario(self.bridge), self.modes, shapes=basis)
        self.locator.extend(response.at_rest()[1][self.modes:], response)
        self.basis = basis

    def _calibration(self, baseline) -> tuple[float, np.ndarray, int]:
        """What the baseline's kept cross-validated training residuals say, once per
        baseline: ρ from one window to the next (``calibration.lag1_correlation``), and the
        between-session variance per baseline mode (Hz²) with its sessions
        (``calibration.between_sessions_variance``); 0, zeros and 0 when it keeps none."""
        if self._cal is None or self._cal[0] is not baseline:
            from bridge_modal.monitoring.calibration import (between_sessions_variance,
                                                             lag1_correlation)
            t = np.asarray(getattr(baseline, "cv_t_s", ()), float)
            R = np.asarray(getattr(baseline, "cv_residuals_hz", ()), float)
            sd = np.sqrt(np.diag(np.asarray(baseline.residual_cov, float)))
            kept = R.ndim == 2 and R.shape[1] == sd.size
            period = float(baseline.window_period_s)
            rho = lag1_correlation(t, R, sd, period) if kept and R.shape[0] >= 3 else 0.0
            var_b, sessions = (between_sessions_variance(t, R, period) if kept
                               else (np.zeros(sd.size), 0))
            self._cal = (baseline, (rho, var_b, sessions))
        return self._cal[1]

    @property
    def shapes_weighed(self) -> bool:
        """Whether any shape row holds evidence yet."""
        return self.locator is not None and self.basis is not None and \
            bool(np.any(self.locator.evidence()[self.modes:]))

    @property
    def shapes_text(self) -> str:
        """Whether shapes are used, in words: "at sensors x,y,… m", why not, or "none yet"."""
        if self.shape_problem or self.shape_note:
            return self.shape_problem or self.shape_note
        if self.basis is None:
            return "none yet"
        text = (f"at sensors {','.join(f'{x:g}' for x in self.basis.positions_m)} m, "
                f"against {self.shapes_against}")
        if not self.shapes_weighed:
            text += f" (not weighed yet: their scatter is learnt from {SHAPE_SCATTER_WINDOWS} " \
                    "windows)"
        return text

    def status(self, prefix: str, hardware_id: str = "") -> dict:
        """The ``<prefix>: spans`` diagnostics status: OK while no change is located, WARN
        when a span (or a pattern) is; per span the estimate, σ and z."""
        e = self.last
        if self.locator is None:
            return {"level": Level.OK, "name": f"{prefix}: spans", "message": self.problem,
                    "hardware_id": hardware_id or prefix, "values": []}
        if e is None:
            return {"level": Level.OK, "name": f"{prefix}: spans",
                    "message": "waiting for identified windows",
                    "hardware_id": hardware_id or prefix,
                    "values": []}
        level = Level.OK if e.attribution == "none" else Level.WARN
        values = [("against", self.against), ("attribution", e.attribution),
                  ("named_spans", ",".join(map(str, e.spans))), ("windows", str(e.windows)),
                  ("windows_skipped_overlapping", str(self.skipped)),
                  ("one_span_change_percent", _fmt(e.one_span_percent)),
                  ("one_span_std_percent", _fmt(e.one_span_std_percent)),
                  ("log_bayes_factor", _fmt(e.log_bayes_factor)),
                  ("call_log_bayes_factor", _fmt(self.locator.call_log_odds)),
                  ("half_life_windows", f"{self.locator.half_life:g}"),
                  ("between_recordings_std_percent",
                   ",".join(_fmt(float(x)) for x in self.between_percent)),
                  ("shapes", self.shapes_text)]
        for s, (c, sd, z) in enumerate(zip(e.change_percent, e.std_percent, e.z)):
            values += [(f"ei_change_percent_{s}", _fmt(c)), (f"std_percent_{s}", _fmt(sd)),
                       (f"z_{s}", _fmt(z))]
        if e.identifiability is not None:
            values.append(("indistinct_spans", " ".join(f"{i}-{j}" for i, j in
                                                         e.identifiability.indistinct)))
            values.append(("condition", _fmt(e.identifiability.condition)))
        return {"level": level, "name": f"{prefix}: spans",
                "message": f"against {self.against}: {e.text}",
                "hardware_id": hardware_id or prefix,
                "values": [{"key": k, "value": v} for k, v in values]}


def _fmt(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.6g}"
