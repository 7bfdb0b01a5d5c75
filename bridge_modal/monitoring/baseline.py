"""What healthy looks like: a model of each mode's (traffic-compensated) frequency under the
environment, learnt from a training period, and the covariance of what it leaves unexplained.

Three models, one per situation:

* ``temperature`` — per mode ``f = a + b·T + c·max(0, T₀ − T)``: linear in the deck
  temperature with a freezing hinge at T₀ (asphalt and bearings stiffen below freezing). T₀ is
  shared by the modes (it is a property of the deck) and chosen by blocked cross-validation
  among −5…5 °C (at least five windows on each side), against the plain linear model (no
  hinge), which wins unless the hinge lowers the cross-validated error by 5 % or more.
* ``factor`` — for sites without temperature: the frequencies, standardised, are projected on
  their ``factors`` leading principal components (the environment moves all modes together);
  what is left is the residual.
* ``mean`` — no model: the residual is the frequency minus its training mean (the baseline of
  a monitor with no environmental compensation).

Outliers — mis-identified windows, which OMA produces now and then — are rejected from the fit
in two passes at 4 robust standard deviations (1.4826 × MAD). The residual covariance comes from
the cross-validated residuals (each block predicted by a fit without it), so it includes the
model's own uncertainty. Frequencies in Hz, temperatures in °C, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from bridge_modal.errors import BridgeModalError

MODELS = ("temperature", "factor", "mean")
#: Cross-validation blocks (contiguous in time: neighbouring windows are correlated).
CV_BLOCKS = 8
#: Outlier rejection at this many robust standard deviations.
REJECT_SIGMA = 4.0
#: A hinge must lower the cross-validated error by this fraction to be kept.
HINGE_GAIN = 0.05
#: Where a freezing knot is looked for (°C): the hinge models frost in the asphalt, the
#: bearings and the soil, so it sits near 0 °C (about 1 °C on KW51); a bend fitted anywhere
#: else would be a free curve that cross-validation on a few hundred windows cannot police.
KNOT_RANGE_C = (-5.0, 5.0)
#: Pairwise correlations are shrunk by n / (n + SHRINK_PAIRS).
SHRINK_PAIRS = 10
#: Floor of the residual correlation matrix's eigenvalues.
MIN_EIGEN = 0.05
#: At least this many windows in which each mode was identified.
MIN_PER_MODE = 12
#: At least this many points on the cold side of a candidate knot.
MIN_BELOW_KNOT = 5


@dataclass(frozen=True)
class TrainingSet:
    """Windows of healthy operation.

    Attributes:
        t_s: window end stamps (s), ascending, (n,).
        frequency_hz: per window and mode (NaN where a mode was not identified), (n, m).
        temperature_c: per window (NaN where none was valid), (n,).
        modes: the 1-based bare mode numbers of the columns.
    """

    t_s: np.ndarray
    frequency_hz: np.ndarray
    temperature_c: np.ndarray
    modes: tuple[int, ...]

    @classmethod
    def of(cls, t_s: Sequence[float], frequency_hz, temperature_c=None,
           modes: Sequence[int] | None = None) -> "TrainingSet":
        """Validated arrays (BridgeModalError naming the field)."""
        t = np.asarray(t_s, float).reshape(-1)
        f = np.asarray(frequency_hz, float)
        if f.ndim == 1:
            f = f[:, None]
        if f.ndim != 2 or f.shape[0] != t.size:
            raise BridgeModalError(f"training: frequency_hz must be (windows, modes) with "
                                   f"{t.size} windows, got shape {f.shape}")
        T = np.full(t.size, np.nan) if temperature_c is None else \
            np.asarray(temperature_c, float).reshape(-1)
        if T.size != t.size:
            raise BridgeModalError(f"training: temperature_c must have {t.size} values, got "
                                   f"{T.size}")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
            raise BridgeModalError("training: t_s must be finite and ascending")
        bad = np.isfinite(f) & (f <= 0)
        if bad.any():
            raise BridgeModalError(f"training: frequency_hz must be > 0, got {f[bad][0]!r}")
        modes = tuple(range(1, f.shape[1] + 1)) if modes is None else tuple(int(k)
                                                                           for k in modes)
        if len(modes) != f.shape[1]:
            raise BridgeModalError(f"training: {f.shape[1]} columns but modes {modes}")
        return cls(t, f, T, modes)


@dataclass(frozen=True)
class ShapeReference:
    """The healthy bridge's identified mode shapes at the sensors, as the span locator reads
    them: the coordinates of ``core.sensitivity.ShapeBasis`` (the bare model's shapes at the
    sensors as the axes; scale- and sign-free), so that a model whose shapes are off (boundary
    conditions, sensor positions, SSI's own bias under traffic) is not read as a tilt.

    Attributes:
        positions_m: the sensors (m from the left abutment), (c,).
        modes: the bare modes 1…modes the coordinates are of.
        mean: per coordinate (modes × (c − 1), mode by mode) the healthy windows' median
            (1; NaN: never seen).
        std: the median's own standard deviation (1): 1.2533 × the windows' robust scatter
            over √n, plus the spread of the training sessions' medians beyond that.
        windows: per coordinate, the windows that had it.
    """

    positions_m: tuple[float, ...]
    modes: int
    mean: np.ndarray
    std: np.ndarray
    windows: tuple[int, ...]

    def to_dict(self) -> dict:
        """JSON-ready (the baseline file's ``shape_reference``)."""
        def nums(a):
            return [None if not math.isfinite(v) else float(v) for v in np.asarray(a, float)]
        return {"positions_m": [float(x) for x in self.positions_m], "modes": int(self.modes),
                "mean": nums(self.mean), "std": nums(self.std),
                "windows": [int(x) for x in self.windows]}


def shape_reference_from_dict(d: object, where: str = "baseline") -> ShapeReference | None:
    """A :class:`ShapeReference` from its mapping (None stays None); BridgeModalError naming
    the field otherwise."""
    if d is None:
        return None
    w = f"{where}: shape_reference"
    if not isinstance(d, dict):
        raise BridgeModalError(f"{w}: expected a mapping, got {d!r}")
    pos, modes = d.get("positions_m"), d.get("modes")
    if not isinstance(pos, list) or len(pos) < 2 or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            for x in pos):
        raise BridgeModalError(f"{w}.positions_m: expected two or more positions (m), got "
                               f"{pos!r}")
    if isinstance(modes, bool) or not isinstance(modes, int) or modes < 1:
        raise BridgeModalError(f"{w}.modes: expected a positive integer, got {modes!r}")
    rows = modes * (len(pos) - 1)
    out = []
    for key in ("mean", "std", "windows"):
        v = d.get(key)
        if not isinstance(v, list) or len(v) != rows or not all(
                x is None or (isinstance(x, (int, float)) and not isinstance(x, bool))
                for x in v):
            raise BridgeModalError(f"{w}.{key}: expected {rows} numbers ({modes} modes × "
                                   f"{len(pos) - 1}), got {v!r}")
        out.append(np.array([math.nan if x is None else x for x in v], float))
    mean, std, n = out
    ok = np.isfinite(mean)
    if np.any(~np.isfinite(std[ok])) or np.any(std[ok] <= 0) or np.any(n < 0):
        raise BridgeModalError(f"{w}.std: expected > 0 wherever mean is given, got "
                               f"{d.get('std')!r}")
    return ShapeReference(tuple(float(x) for x in pos), modes, mean, std,
                          tuple(int(x) for x in n))


@dataclass(frozen=True)
class Baseline:
    """A fitted baseline (see the module doc).

    Attributes:
        model: "temperature", "factor" or "mean".
        modes: 1-based bare mode numbers, (m,).
        coefficients: temperature model: per mode (a Hz, b Hz/°C, c Hz/°C), (m, 3); factor
            model: the training mean (Hz) in column 0; mean model: the mean in column 0.
        knot_c: T₀ of the hinge (°C; NaN: no hinge).
        scale_hz: factor model: each mode's training standard deviation (Hz), (m,).
        components: factor model: the retained principal directions, (m, k).
        residual_cov: covariance of the cross-validated residuals (Hz²), (m, m).
        windows: training windows used (after outlier rejection), per mode, (m,).
        rejected: windows rejected as outliers, per mode, (m,).
        temperature_range_c: (min, max) of the training temperatures (NaN, NaN if none).
        window_period_s: median spacing of the training windows (s).
        t_range_s: (first, last) training window stamp (s).
        cv_rms_hz: cross-validated RMS residual per mode (Hz), (m,).
        raw_std_hz: standard deviation of the training frequencies per mode (Hz), (m,).
        bridge: the bridge it was learnt on ({"spans", "flexural_rigidity",
            "mass_per_length"}), or None when unknown (CSV input).
        training_windows: windows in the training period, identified or not (0: unknown,
            a file from before this was kept).
        found: per mode, the training windows in which it was identified, (m,) (empty:
            unknown). With ``training_windows`` it says how often a healthy window misses a
            mode, so that a mode lost after training can be told from a mode often missed.
        longest_miss: per mode, the longest run of consecutive training windows without it
            while some other mode was found, (m,) (empty: unknown). Misses come in runs (busy
            hours, wind): no run this long is ever called a lost mode.
        tracking: how untracked (slot) inputs were tracked to modes — ``{"references_hz":
            [...], "match_percent": p, "min_mpc": x}`` — so that a check tracks them the same
            way (None: the inputs were tracked already).
        cv_t_s, cv_residuals_hz: the training windows' stamps (s), (n,), and their
            cross-validated residuals (Hz, NaN where not predicted), (n, m), outliers
            included: the healthy windows the baseline did not see, on which the alarm limits
            are calibrated (:mod:`~bridge_modal.monitoring.calibration`); empty in a file
            from before this was kept.
        shape_reference: the healthy shapes at the sensors the span locator judges shapes
            against (:class:`ShapeReference`; None: against the bare model's).
    """

    model: str
    modes: tuple[int, ...]
    coefficients: np.ndarray
    knot_c: float
    scale_hz: np.ndarray
    components: np.ndarray
    residual_cov: np.ndarray
    windows: tuple[int, ...]
    rejected: tuple[int, ...]
    temperature_range_c: tuple[float, float]
    window_period_s: float
    t_range_s: tuple[float, float]
    cv_rms_hz: np.ndarray
    raw_std_hz: np.ndarray
    bridge: dict | None = field(default=None)
    training_windows: int = 0
    found: tuple[int, ...] = ()
    longest_miss: tuple[int, ...] = ()
    tracking: dict | None = None
    cv_t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cv_residuals_hz: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    shape_reference: ShapeReference | None = None

    @property
    def dof(self) -> int:
        """Dimensions of the residual space (modes, less the factors for the factor model)."""
        return len(self.modes) - (self.components.shape[1] if self.model == "factor" else 0)

    @property
    def needs_temperature(self) -> bool:
        """Whether an assessment needs the window's temperature."""
        return self.model == "temperature"

    def expected(self, temperature_c: float = math.nan) -> np.ndarray:
        """The healthy frequency of each mode (Hz) at ``temperature_c`` (°C). For the factor
        and mean models, the training mean (the factor model's expectation depends on the
        window itself: see :meth:`residuals`)."""
        c = self.coefficients
        if self.model != "temperature":
            return c[:, 0].copy()
        T = float(temperature_c)
        hinge = max(0.0, self.knot_c - T) if math.isfinite(self.knot_c) else 0.0
        return c[:, 0] + c[:, 1] * T + c[:, 2] * hinge

    def residuals(self, frequency_hz: ArrayLike,
                  temperature_c: float = math.nan) -> np.ndarray:
        """Measured − expected per mode (Hz; NaN where a mode is missing). Factor model: the
        part of the standardised vector outside the retained components, back in Hz (the
        scores are fitted to the modes present)."""
        f = np.asarray(frequency_hz, float)
        if f.shape != (len(self.modes),):
            raise BridgeModalError(f"baseline: expected {len(self.modes)} frequencies, got "
                                   f"{f.shape}")
        if self.model == "temperature" and not math.isfinite(temperature_c):
            raise BridgeModalError("baseline: the temperature model needs a temperature")
        if self.model != "factor":
            return f - self.expected(temperature_c)
        z = (f - self.coefficients[:, 0]) / self.scale_hz
        ok = np.isfinite(z)
        out = np.full(f.shape, np.nan)
        V = self.components[ok]
        if ok.sum() <= self.components.shape[1]:
            return out
        score, *_ = np.linalg.lstsq(V, z[ok], rcond=None)
        out[ok] = (z[ok] - V @ score) * self.scale_hz[ok]
        return out

    def t2(self, residual_hz: np.ndarray) -> tuple[float, int]:
        """Hotelling T² of a residual vector over its finite entries, and its dimension (the
        factor model drops the retained directions: pseudo-inverse of rank m − k)."""
        r = np.asarray(residual_hz, float)
        ok = np.isfinite(r)
        if not ok.any():
            return math.nan, 0
        S = self.residual_cov[np.ix_(ok, ok)]
        if self.model == "factor":
            p = int(ok.sum()) - self.components.shape[1]
            if p < 1:
                return math.nan, 0
            w, U = np.linalg.eigh(S)
            keep = np.argsort(w)[::-1][:p]
            proj = U[:, keep].T @ r[ok]
            return float(np.sum(proj ** 2 / w[keep])), p
        return float(r[ok] @ np.linalg.solve(S, r[ok])), int(ok.sum())

    # --- file form -----------------------------------------------------------------------
    def to_dict(self) -> dict:
        """A JSON-ready mapping (see :func:`baseline_from_dict`)."""
        def nums(a):
            return [None if not math.isfinite(v) else float(v)
                    for v in np.asarray(a, float).ravel()]
        return {"model": self.model, "modes": list(self.modes),
                "coefficients": [nums(r) for r in self.coefficients],
                "knot_c": None if not math.isfinite(self.knot_c) else float(self.knot_c),
                "scale_hz": nums(self.scale_hz),
                "components": [nums(r) for r in self.components],
                "residual_cov": [nums(r) for r in self.residual_cov],
                "windows": list(self.windows), "rejected": list(self.rejected),
                "temperature_range_c": nums(self.temperature_range_c),
                "window_period_s": float(self.window_period_s),
                "t_range_s": nums(self.t_range_s), "cv_rms_hz": nums(self.cv_rms_hz),
                "raw_std_hz": nums(self.raw_std_hz), "bridge": self.bridge,
                "training_windows": int(self.training_windows), "found": list(self.found),
                "longest_miss": list(self.longest_miss), "tracking": self.tracking,
                "cv_t_s": nums(self.cv_t_s),
                "cv_residuals_hz": [nums(r) for r in self.cv_residuals_hz],
                "shape_reference": None if self.shape_reference is None
                else self.shape_reference.to_dict()}

    def miss_share(self, j: int) -> float:
        """How often a healthy window misses mode column ``j`` (1): Laplace's rule of
        succession on the training counts — (misses + 1) / (windows + 2), never 0 from a
        finite training — or NaN when the file does not say."""
        n = self.training_windows
        if not self.found or n <= 0:
            return math.nan
        return (n - self.found[j] + 1) / (n + 2)


def baseline_from_dict(d: object, where: str = "baseline") -> Baseline:
    """A :class:`Baseline` from :meth:`Baseline.to_dict`'s mapping; BridgeModalError naming the
    field when anything is missing, mistyped or inconsistent."""
    if not isinstance(d, dict):
        raise BridgeModalError(f"{where}: expected a mapping, got {type(d).__name__}")

    def arr(key):
        if key not in d:
            raise BridgeModalError(f"{where}: missing {key!r}")
        try:
            a = np.array([[np.nan if v is None else v for v in r] if isinstance(r, list)
                          else (np.nan if r is None else r) for r in d[key]], dtype=float)
        except (TypeError, ValueError):
            raise BridgeModalError(f"{where}: {key}: expected numbers") from None
        return a

    model = d.get("model")
    if model not in MODELS:
        raise BridgeModalError(f"{where}: model: expected one of {', '.join(MODELS)}, got "
                               f"{model!r}")
    modes = d.get("modes")
    if not isinstance(modes, list) or not modes or not all(
            isinstance(k, int) and not isinstance(k, bool) and k >= 1 for k in modes):
        raise BridgeModalError(f"{where}: modes: expected positive integers, got {modes!r}")
    m = len(modes)
    coef, cov = arr("coefficients"), arr("residual_cov")
    comps = arr("components")
    if coef.shape != (m, 3) or cov.shape != (m, m):
        raise BridgeModalError(f"{where}: coefficients / residual_cov: shapes {coef.shape} / "
                               f"{cov.shape} do not fit {m} modes")
    if model == "factor" and (comps.ndim != 2 or comps.shape[0] != m or comps.shape[1] < 1):
        raise BridgeModalError(f"{where}: components: shape {comps.shape} does not fit {m} "
                               "modes")
    if not np.all(np.isfinite(cov)) or np.any(np.linalg.eigvalsh((cov + cov.T) / 2) <= 0):
        raise BridgeModalError(f"{where}: residual_cov: must be finite and positive definite")
    try:
        knot = d.get("knot_c")
        knot = math.nan if knot is None else float(knot)
        b = Baseline(model, tuple(modes), coef, knot,
                     arr("scale_hz").reshape(-1) if d.get("scale_hz") else np.ones(m),
                     comps.reshape(m, -1) if comps.size else np.zeros((m, 0)), cov,
                     tuple(int(x) for x in d["windows"]), tuple(int(x) for x in d["rejected"]),
                     tuple(arr("temperature_range_c").reshape(-1)[:2]),
                     float(d["window_period_s"]), tuple(arr("t_range_s").reshape(-1)[:2]),
                     arr("cv_rms_hz").reshape(-1), arr("raw_std_hz").reshape(-1),
                     d.get("bridge"), int(d.get("training_windows") or 0),
                     tuple(int(x) for x in d.get("found") or ()),
                     tuple(int(x) for x in d.get("longest_miss") or ()),
                     _tracking(d.get("tracking"), where),
                     *_cv(d, m, where),
                     shape_reference=shape_reference_from_dict(d.get("shape_reference"),
                                                               where))
    except (KeyError, TypeError, ValueError) as exc:
        raise BridgeModalError(f"{where}: malformed ({type(exc).__name__}: {exc})") from None
    if not b.window_period_s > 0:
        raise BridgeModalError(f"{where}: window_period_s: must be > 0, got "
                               f"{b.window_period_s!r}")
    if b.found and (len(b.found) != m or b.training_windows < max(b.found) or
                    min(b.found) < 0):
        raise BridgeModalError(f"{where}: found: expected {m} counts within 0…"
                               f"{b.training_windows} (training_windows), got {list(b.found)}")
    if b.longest_miss and (len(b.longest_miss) != m or min(b.longest_miss) < 0):
        raise BridgeModalError(f"{where}: longest_miss: expected {m} counts ≥ 0, got "
                               f"{list(b.longest_miss)}")
    if b.tracking is not None and len(b.tracking["references_hz"]) != m:
        raise BridgeModalError(f"{where}: tracking.references_hz: expected {m} frequencies, "
                               f"got {len(b.tracking['references_hz'])}")
    return b


def _cv(d: dict, m: int, where: str) -> tuple[np.ndarray, np.ndarray]:
    """The calibration windows (``cv_t_s``, ``cv_residuals_hz``), validated; empty when the
    file has none."""
    t, r = d.get("cv_t_s") or [], d.get("cv_residuals_hz") or []
    if not isinstance(t, list) or not isinstance(r, list) or len(t) != len(r):
        raise BridgeModalError(f"{where}: cv_t_s / cv_residuals_hz: expected two lists of "
                               "the same length")
    if not t:
        return np.zeros(0), np.zeros((0, m))
    try:
        ts = np.array([np.nan if v is None else v for v in t], dtype=float)
        R = np.array([[np.nan if v is None else v for v in row] for row in r], dtype=float)
    except (TypeError, ValueError):
        raise BridgeModalError(f"{where}: cv_residuals_hz: expected rows of numbers") from None
    if R.shape != (ts.size, m) or not np.all(np.isfinite(ts)) or np.any(np.diff(ts) < 0):
        raise BridgeModalError(f"{where}: cv_residuals_hz: expected {ts.size} rows of {m} and "
                               "ascending finite cv_t_s")
    return ts, R


def _tracking(d: object, where: str) -> dict | None:
    """The ``tracking`` entry, validated (None stays None)."""
    if d is None:
        return None
    if not isinstance(d, dict):
        raise BridgeModalError(f"{where}: tracking: expected a mapping, got {d!r}")
    refs = d.get("references_hz")
    if not isinstance(refs, list) or not refs or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            and x > 0 for x in refs):
        raise BridgeModalError(f"{where}: tracking.references_hz: expected positive Hz, got "
                               f"{refs!r}")
    band = d.get("match_percent", 3.0)
    mpc = d.get("min_mpc", 0.0)
    for key, v, lo, hi in (("match_percent", band, 0.0, 50.0), ("min_mpc", mpc, 0.0, 1.0)):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not lo <= v <= hi:
            raise BridgeModalError(f"{where}: tracking.{key}: expected a number in {lo:g}…"
                                   f"{hi:g}, got {v!r}")
    if not band > 0:
        raise BridgeModalError(f"{where}: tracking.match_percent: must be > 0, got {band!r}")
    return {"references_hz": [float(x) for x in refs], "match_percent": float(band),
            "min_mpc": float(mpc)}


# --- fitting ------------------------------------------------------------------------------
def _design(T: np.ndarray, knot: float) -> np.ndarray:
    cols = [np.ones_like(T), T]
    if math.isfinite(knot):
        cols.append(np.maximum(0.0, knot - T))
    return np.column_stack(cols)


def _blocks(n: int) -> list[np.ndarray]:
    k = max(2, min(CV_BLOCKS, n // 5))
    return [b for b in np.array_split(np.arange(n), k) if b.size]


def _robust_sigma(r: np.ndarray) -> float:
    r = r[np.isfinite(r)]
    if r.size == 0:
        return math.nan
    return 1.4826 * float(np.median(np.abs(r - np.median(r))))


def _fit_temperature_mode(T, f, knot) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients (a, b, c) and the kept-row mask after outlier rejection."""
    keep = np.isfinite(T) & np.isfinite(f)
    for _ in range(2):
        X = _design(T[keep], knot)
        beta, *_ = np.linalg.lstsq(X, f[keep], rcond=None)
        r = f - _design(np.nan_to_num(T), knot) @ beta
        s = _robust_sigma(r[keep])
        if not s > 0:
            break
        keep = keep & (np.abs(r) <= REJECT_SIGMA * s)
    X = _design(T[keep], knot)
    beta, *_ = np.linalg.lstsq(X, f[keep], rcond=None)
    return np.append(beta, 0.0)[:3] if not math.isfinite(knot) else beta, keep


def _cv_temperature(T, F, knot) -> np.ndarray:
    """Cross-validated residuals (n, m) of the temperature model with hinge ``knot`` (°C; NaN:
    linear), Hz; NaN where not predicted or rejected."""
    n, m = F.shape
    res = np.full((n, m), np.nan)
    for blk in _blocks(n):
        train = np.ones(n, bool)
        train[blk] = False
        for j in range(m):
            Tt, ft = T[train], F[train, j]
            ok = np.isfinite(Tt) & np.isfinite(ft)
            if ok.sum() < 4 or (math.isfinite(knot) and np.sum(Tt[ok] < knot) <
                                MIN_BELOW_KNOT):
                continue
            beta, kept = _fit_temperature_mode(Tt, ft, knot)
            pred = beta[0] + beta[1] * T[blk] + (beta[2] * np.maximum(0.0, knot - T[blk])
                                                 if math.isfinite(knot) else 0.0)
            res[blk, j] = F[blk, j] - pred
    return res


def _robust_cov(res: np.ndarray) -> np.ndarray:
    """Covariance of residual rows with outliers (beyond REJECT_SIGMA robust σ in a mode) left
    out. Modes are found in different windows, so correlations are estimated pairwise, shrunk
    towards zero by n_ij / (n_ij + SHRINK_PAIRS) (a pair seen together a few times says little),
    and the correlation matrix's eigenvalues are floored at MIN_EIGEN, so that no direction
    is trusted to be quieter than the data can show."""
    m = res.shape[1]
    r = res.copy()
    for j in range(m):
        s = _robust_sigma(r[:, j])
        if s > 0:
            r[np.abs(r[:, j] - np.nanmedian(r[:, j])) > REJECT_SIGMA * s, j] = np.nan
    sd = np.array([float(np.nanstd(r[:, j])) if np.isfinite(r[:, j]).sum() > 1 else 0.0
                   for j in range(m)])
    sd = np.where(sd > 0, sd, max(float(np.max(sd, initial=0.0)), 1e-12))
    R = np.eye(m)
    for i in range(m):
        for j in range(i + 1, m):
            ok = np.isfinite(r[:, i]) & np.isfinite(r[:, j])
            n_ij = int(ok.sum())
            if n_ij < 3:
                continue
            a, b = r[ok, i] - r[ok, i].mean(), r[ok, j] - r[ok, j].mean()
            den = math.sqrt(float(np.sum(a * a) * np.sum(b * b)))
            if den > 0:
                R[i, j] = R[j, i] = float(np.sum(a * b)) / den * n_ij / (n_ij + SHRINK_PAIRS)
    w, U = np.linalg.eigh(R)
    R = (U * np.maximum(w, MIN_EIGEN)) @ U.T
    d = np.sqrt(np.diag(R))
    R = R / np.outer(d, d)
    return R * np.outer(sd, sd)


def fit_baseline(data: TrainingSet, model: str = "temperature", *, factors: int = 1,
                 bridge: dict | None = None, min_windows: int | None = None,
                 tracking: dict | None = None) -> Baseline:
    """Learn a :class:`Baseline` from healthy windows (see the module doc). Raises
    BridgeModalError naming what is short: too few windows (at least ``min_windows``, default
    max(10, 3·(modes + 2))), no temperature for the temperature model, too few modes for the
    factor model. ``tracking``: how slot inputs were tracked (stored, see
    :class:`Baseline`)."""
    if model not in MODELS:
        raise BridgeModalError(f"baseline model: expected one of {', '.join(MODELS)}, got "
                               f"{model!r}")
    t, F, T = data.t_s, data.frequency_hz, data.temperature_c
    n, m = F.shape
    need = min_windows if min_windows is not None else max(10, 3 * (m + 2))
    counts = np.sum(np.isfinite(F), axis=0)
    if n < need or counts.min(initial=n) < MIN_PER_MODE:
        raise BridgeModalError(f"training: {n} windows, the fewest for one mode "
                               f"{int(counts.min(initial=0))}; at least {need} windows, and "
                               f"{MIN_PER_MODE} per mode, are needed for {m} modes")
    period = float(np.median(np.diff(t))) if n > 1 else math.nan
    if not period > 0:
        raise BridgeModalError("training: the windows' stamps must differ (window period 0)")
    raw_std = np.nanstd(F, axis=0)
    T_ok = np.isfinite(T)
    trange = (float(np.min(T[T_ok])), float(np.max(T[T_ok]))) if T_ok.any() else \
        (math.nan, math.nan)
    comps = np.zeros((m, 0))
    scale = np.ones(m)
    knot = math.nan
    if model == "temperature":
        if T_ok.sum() < need:
            raise BridgeModalError(f"training: {int(T_ok.sum())} windows have a temperature; "
                                   f"the temperature model needs {need}")
        coef, knot, res, kept = _fit_temperature(T, F, raw_std)
    elif model == "mean":
        coef, res, kept = _fit_mean(F)
    else:
        if not 1 <= factors < m:
            raise BridgeModalError(f"baseline factors: must be in 1…{m - 1} for {m} modes, "
                                   f"got {factors!r}")
        coef, comps, scale, res, kept = _fit_factor(F, factors)
    cov = _robust_cov(res)
    cv_rms = np.sqrt(np.diag(cov))
    return Baseline(model, data.modes, coef, knot, scale, comps, cov, tuple(int(k) for k in kept),
                    tuple(int(n_j - k) for n_j, k in zip(counts, kept)), trange, period,
                    (float(t[0]), float(t[-1])), cv_rms, raw_std, bridge, int(n),
                    tuple(int(c) for c in counts), _longest_miss(F),
                    _tracking(tracking, "tracking"), t.copy(), np.asarray(res, float))


def _fit_temperature(T: np.ndarray, F: np.ndarray, raw_std: np.ndarray
                     ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """The temperature model: linear in T per mode, with a freezing hinge at the knot (°C,
    on a 0.5 °C grid) whose cross-validated residuals are best, if it beats the plain line by
    HINGE_GAIN. (Coefficients (modes, 3); the knot, NaN for none; cross-validated residuals
    (windows, modes), Hz; windows kept per mode.)"""
    m = F.shape[1]
    T_ok = np.isfinite(T)

    def score(res):
        ok = np.isfinite(res).any(axis=0)
        return float(np.sum(np.nanmean(res[:, ok] ** 2, axis=0)
                            / np.maximum(raw_std[ok] ** 2, 1e-30)))
    linear_res = _cv_temperature(T, F, math.nan)
    linear = score(linear_res)
    best, best_res, knot = math.inf, linear_res, math.nan
    Ts = np.sort(T[T_ok])
    if Ts.size > 2 * MIN_BELOW_KNOT:
        lo = max(KNOT_RANGE_C[0], float(Ts[MIN_BELOW_KNOT]))
        hi = min(KNOT_RANGE_C[1], float(Ts[-MIN_BELOW_KNOT]))
        for k in np.arange(math.floor(lo * 2) / 2, hi + 1e-9, 0.5):
            if np.sum(Ts < k) < MIN_BELOW_KNOT or np.sum(Ts > k) < MIN_BELOW_KNOT:
                continue
            res = _cv_temperature(T, F, float(k))
            if np.any(np.isfinite(linear_res).any(axis=0) & ~np.isfinite(res).any(axis=0)):
                continue        # some mode has too few windows below this knot
            s = score(res)
            if s < best:
                best, best_res, knot = s, res, float(k)
    # The best knot, if it beats the plain linear model by HINGE_GAIN; else no hinge.
    if not best < linear * (1.0 - HINGE_GAIN):
        best_res, knot = linear_res, math.nan
    coef = np.zeros((m, 3))
    kept = np.zeros(m, int)
    for j in range(m):
        coef[j], keep = _fit_temperature_mode(T, F[:, j], knot)
        kept[j] = int(keep.sum())
    return coef, knot, best_res, kept


def _fit_mean(F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mean model: each mode's mean after outlier rejection. (Coefficients (modes, 3);
    cross-validated residuals (windows, modes), Hz; windows kept per mode.)"""
    n, m = F.shape
    coef = np.zeros((m, 3))
    res = np.full((n, m), np.nan)
    kept = np.zeros(m, int)
    for j in range(m):
        f = F[:, j]
        med, s = np.nanmedian(f), _robust_sigma(f)
        keep = np.isfinite(f) & (np.abs(f - med) <= REJECT_SIGMA * s if s > 0 else True)
        coef[j, 0] = float(np.mean(f[keep]))
        kept[j] = int(keep.sum())
        for blk in _blocks(n):
            train = np.ones(n, bool)
            train[blk] = False
            res[blk, j] = f[blk] - np.mean(f[train & keep])
    return coef, res, kept


def _longest_miss(F: np.ndarray) -> tuple[int, ...]:
    """Per column, the longest run of rows (in order) without it while another column has a
    value; rows with no value at all neither extend nor end a run."""
    found = np.isfinite(F)
    out = []
    for j in range(F.shape[1]):
        run = best = 0
        for i in range(F.shape[0]):
            if found[i, j]:
                run = 0
            elif found[i].any():
                run += 1
                best = max(best, run)
        out.append(best)
    return tuple(out)


def _pca(Z: np.ndarray, k: int) -> np.ndarray:
    w, U = np.linalg.eigh(np.cov(Z, rowvar=False))
    return U[:, np.argsort(w)[::-1][:k]]


def _fit_factor(F: np.ndarray, k: int):
    n, m = F.shape
    complete = np.all(np.isfinite(F), axis=1)
    if complete.sum() < max(10, 3 * m):
        raise BridgeModalError(f"training: {int(complete.sum())} windows have every mode; the "
                               f"factor model needs {max(10, 3 * m)}")
    keep = complete.copy()
    for _ in range(2):
        mu, sd = F[keep].mean(axis=0), F[keep].std(axis=0)
        sd = np.where(sd > 0, sd, 1.0)
        Z = (F - mu) / sd
        V = _pca(Z[keep], k)
        E = np.where(complete[:, None], Z - (np.nan_to_num(Z) @ V) @ V.T, np.nan)
        s = np.array([_robust_sigma(E[keep, j]) for j in range(m)])
        out = np.any(np.abs(np.nan_to_num(E)) > REJECT_SIGMA * np.where(s > 0, s, np.inf),
                     axis=1)
        keep = complete & ~out
    mu, sd = F[keep].mean(axis=0), F[keep].std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    V = _pca(((F - mu) / sd)[keep], k)
    res = np.full((n, m), np.nan)
    for blk in _blocks(n):
        train = keep.copy()
        train[blk] = False
        mu_b, sd_b = F[train].mean(axis=0), F[train].std(axis=0)
        sd_b = np.where(sd_b > 0, sd_b, 1.0)
        Vb = _pca(((F[train] - mu_b) / sd_b), k)
        # Signs of principal directions are arbitrary: align with the full fit's.
        Vb *= np.sign(np.sum(Vb * V, axis=0))
        Zb = (F[blk] - mu_b) / sd_b
        res[blk] = (Zb - (Zb @ Vb) @ Vb.T) * sd_b
    res[~complete] = np.nan
    coef = np.zeros((m, 3))
    coef[:, 0] = mu
    return coef, V, sd, res, np.full(m, int(keep.sum()))
