"""One beam section between two nodes (a support, a wheel or an abutment): its exact solution.

Paper, Eq. (3): on a section of uniform EI and m, free harmonic vibration at ω has the shape
``φ(ξ) = A sin βξ + B cos βξ + C sinh βξ + D cosh βξ`` with ``β⁴ = m ω² / EI``. Instead of
carrying A…D as unknowns (the paper's numerical assembly), we condense each section onto its end
deflections and slopes ``(w1, θ1, w2, θ2)``, θ = dw/dx. That gives the section's exact dynamic
stiffness matrix (Williams & Kennedy), symmetric, so the assembled problem has an inertia and the
Wittrick–Williams count applies (``counting.py``). The roots are the same as the paper's
``det H = 0``: both are exact statements of the same boundary-value problem.

With ``λ = βL``, ``c, s = cos λ, sin λ``, ``C, S = cosh λ, sinh λ`` and ``Δ = 1 − cC``::

    K = EI · [[ F1/L³,  F2/L², -F4/L³,  F5/L²],
              [ F2/L²,  F3/L,  -F5/L²,  F6/L ],
              [-F4/L³, -F5/L²,  F1/L³, -F2/L²],
              [ F5/L²,  F6/L,  -F2/L²,  F3/L ]]
    F1 = λ³(cS + sC)/Δ   F2 = λ² sS/Δ   F3 = λ(sC − cS)/Δ
    F4 = λ³(s + S)/Δ     F5 = λ²(C − c)/Δ   F6 = λ(S − s)/Δ

Two numerical hazards are handled here, once:

* large λ (long sections, high modes): numerators and Δ are divided by cosh λ, so nothing
  overflows (the paper's global sinh/cosh overflow once βx passes about 710);
* small λ (short sections between close wheels, low frequencies): Δ ≈ λ⁴/6 cancels
  catastrophically, so below ``SMALL_LAMBDA`` every F is a ratio of power series whose leading
  terms were divided out exactly (rational arithmetic at import). At λ → 0 they tend to the static
  values 12, 6, 4, 12, 6, 2.

``delta_scaled = Δ / cosh λ`` is the section's part of the characteristic function: it vanishes at
the section's clamped–clamped frequencies, where its stiffness has poles.
"""

from __future__ import annotations

from fractions import Fraction
from math import factorial

import numpy as np

#: Below this λ the power series are used (they converge fast there; above it the closed forms
#: lose at most a factor ~6 to cancellation).
SMALL_LAMBDA = 1.5
_SERIES_DEGREE = 48
_SERIES_TERMS = 10           # powers of λ⁴ kept: the last is λ³⁶/36!-small at λ = 1.5


def _taylor(kind: str, degree: int) -> list[Fraction]:
    """Exact Taylor coefficients of sin, cos, sinh or cosh up to ``degree``."""
    out = [Fraction(0)] * (degree + 1)
    for k in range(degree + 1):
        if kind in ("sin", "sinh") and k % 2 == 1:
            sign = (-1) ** ((k - 1) // 2) if kind == "sin" else 1
            out[k] = Fraction(sign, factorial(k))
        elif kind in ("cos", "cosh") and k % 2 == 0:
            sign = (-1) ** (k // 2) if kind == "cos" else 1
            out[k] = Fraction(sign, factorial(k))
    return out


def _mul(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    n = len(a)
    out = [Fraction(0)] * n
    for i, ai in enumerate(a):
        if ai:
            for j in range(n - i):
                out[i + j] += ai * b[j]
    return out


def _add(a: list[Fraction], b: list[Fraction], sign: int = 1) -> list[Fraction]:
    return [x + sign * y for x, y in zip(a, b)]


def _series_in_z(coeffs: list[Fraction], power: int, n_terms: int) -> list[Fraction]:
    """``coeffs`` divided by λ^power, as exact coefficients of powers of z = λ⁴ (every one of
    these series has only powers of λ⁴ left; the dropped and skipped terms must be zero)."""
    assert all(c == 0 for c in coeffs[:power]), "leading terms must vanish"
    shifted = coeffs[power:]
    assert all(c == 0 for i, c in enumerate(shifted[:4 * n_terms]) if i % 4), "powers of λ⁴ only"
    return [shifted[4 * i] for i in range(n_terms)]


def _build_series() -> list[list[Fraction]]:
    """Exact coefficients in z = λ⁴ of the numerators N1…N6 and of D = Δ/λ⁴ (7 lists)."""
    d = _SERIES_DEGREE
    s, c, sh, ch = (_taylor(k, d) for k in ("sin", "cos", "sinh", "cosh"))
    one = [Fraction(1)] + [Fraction(0)] * d
    series = [
        (_add(_mul(c, sh), _mul(s, ch)), 1),      # cS + sC ~ 2λ
        (_mul(s, sh), 2),                         # sS ~ λ²
        (_add(_mul(s, ch), _mul(c, sh), -1), 3),  # sC − cS ~ 2λ³/3
        (_add(s, sh), 1),                         # s + S ~ 2λ
        (_add(ch, c, -1), 2),                     # C − c ~ λ²
        (_add(sh, s, -1), 3),                     # S − s ~ λ³/3
        (_add(one, _mul(c, ch), -1), 4),          # Δ = 1 − cC ~ λ⁴/6
    ]
    return [_series_in_z(cf, p, _SERIES_TERMS) for cf, p in series]


_EXACT = _build_series()
_SERIES = np.array([[float(c) for c in col] for col in _EXACT]).T          # (terms, 7)
_POWERS = np.array([3, 2, 1, 3, 2, 1])

# K in nondimensional unknowns (w1, Lθ1, w2, Lθ2) is (EI/L³)·Kn with Kn a signed pattern of
# F1…F6; as integer weights over (N1…N6) (each F_k = N_k / D):
_KN = np.zeros((4, 4, 6), dtype=np.int64)
for (i, j), (k, sign) in {(0, 0): (0, 1), (0, 1): (1, 1), (0, 2): (3, -1), (0, 3): (4, 1),
                          (1, 1): (2, 1), (1, 2): (4, -1), (1, 3): (5, 1), (2, 2): (0, 1),
                          (2, 3): (1, -1), (3, 3): (2, 1)}.items():
    _KN[i, j, k] = _KN[j, i, k] = sign

#: Rigid-link bases of a short section (see ``short_section_matrices``): the child end's
#: nondimensional unknowns are the parent's carried rigidly plus a deformation.
#: "R": child on the right, unknowns (parent, deformation); "L": child on the left,
#: unknowns (deformation, parent).
_LINK = {
    "R": np.array([[1, 0, 0, 0], [0, 1, 0, 0], [1, 1, 1, 0], [0, 1, 0, 1]], dtype=np.int64),
    "L": np.array([[1, 0, 1, -1], [0, 1, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=np.int64),
}


def _short_series(kind: str) -> np.ndarray:
    """(terms, 16) coefficients in z of the numerators of Gᵀ Kn G (over the common D), summed
    in exact arithmetic: the large rigid-body terms cancel here, not in floating point."""
    G = _LINK[kind]
    weights = np.einsum("ai,bj,abk->ijk", G, G, _KN)                      # (4, 4, 6)
    out = np.zeros((_SERIES_TERMS, 16))
    for idx in range(16):
        i, j = divmod(idx, 4)
        acc = [Fraction(0)] * _SERIES_TERMS
        for k in range(6):
            wgt = int(weights[i, j, k])
            if wgt:
                acc = [a + wgt * b for a, b in zip(acc, _EXACT[k])]
        out[:, idx] = [float(a) for a in acc]
    return out


_SHORT_SERIES = {kind: _short_series(kind) for kind in _LINK}


def frequency_parameter(omega_rad_s: np.ndarray, length_m: np.ndarray,
                        flexural_rigidity: np.ndarray, mass_per_length: np.ndarray) -> np.ndarray:
    """λ = L (m ω² / EI)^¼ (dimensionless), broadcast over the inputs."""
    return length_m * np.sqrt(np.abs(omega_rad_s)) * (mass_per_length / flexural_rigidity) ** 0.25


def stiffness_functions(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The six dimensionless stiffness functions F1…F6 and Δ/cosh λ.

    Both forms are evaluated everywhere and the right one picked per element: fewer numpy
    calls than masking, and this function sits in the solver's innermost loop.

    Args:
        lam: λ ≥ 0, any shape.

    Returns:
        ``(F, delta_scaled)``: ``F`` has shape ``lam.shape + (6,)``; ``delta_scaled`` has
        ``lam.shape``.
    """
    lam = np.asarray(lam, dtype=float)
    small = lam < SMALL_LAMBDA
    with np.errstate(all="ignore"):
        # Series: N_k(z) / D(z), z = λ⁴ (λ clipped so the unused values stay finite).
        ls = np.minimum(lam, SMALL_LAMBDA)
        z = ls ** 4
        ser = (z[..., None] ** np.arange(_SERIES_TERMS)) @ _SERIES       # (..., 7)
        F_small = ser[..., :6] / ser[..., 6:7]
        dsc_small = z * ser[..., 6] / np.cosh(ls)
        # Closed forms scaled by cosh λ.
        c, s = np.cos(lam), np.sin(lam)
        e = np.exp(-2.0 * lam)
        t = (1.0 - e) / (1.0 + e)                  # tanh λ
        h = 2.0 * np.exp(-lam) / (1.0 + e)         # sech λ
        ct, sh_ = c * t, s * h
        dsc_large = h - c                          # Δ / cosh λ
        nums = np.stack((ct + s, s * t, s - ct, sh_ + t, 1.0 - c * h, t - sh_), axis=-1)
        F_large = lam[..., None] ** _POWERS * nums / dsc_large[..., None]
    F = np.where(small[..., None], F_small, F_large)
    delta_scaled = np.where(small, dsc_small, dsc_large)
    return F, delta_scaled


def stiffness_derivatives(lam: np.ndarray) -> np.ndarray:
    """dF_k/dz of the six stiffness functions, z = λ⁴ (so ∂K/∂ω² = m L · P (dKn/dz) P).

    With the exact section shape between given end values, ``dᵀ (∂K/∂ω²) d = −∫ m φ² dx``
    (K(ω) makes the section's energy functional stationary over interior shapes), so these give
    a section's kinetic energy from its end values alone, without integrating the shape. Below
    ``SMALL_LAMBDA`` they come from the series (the quotient rule on N_k(z)/D(z): no
    cancellation, the static parts are constants); above it from the closed forms
    differentiated in λ. At λ → 0 they tend to minus the consistent mass matrix's
    coefficients, (−156, −22, −4, 54, 13, 3)/420.

    Args:
        lam: λ > 0, any shape.

    Returns:
        shape ``lam.shape + (6,)``.
    """
    lam = np.asarray(lam, dtype=float)
    out = np.empty(lam.shape + (6,))
    small = lam < SMALL_LAMBDA
    with np.errstate(all="ignore"):
        z = lam[small] ** 4
        # Horner for the series and their z-derivatives together.
        ser = np.zeros(z.shape + (7,))
        dser = np.zeros(z.shape + (7,))
        for t in range(_SERIES_TERMS - 1, -1, -1):
            dser = dser * z[:, None] + ser
            ser = ser * z[:, None] + _SERIES[t]
        N, D, dN, dD = ser[:, :6], ser[:, 6:7], dser[:, :6], dser[:, 6:7]
        out[small] = (dN * D - N * dD) / (D * D)
        # F = λ^p · num / d with t = tanh, h = sech: t' = h², h' = −t h, d = h − c.
        x = lam[~small]
        c, s = np.cos(x), np.sin(x)
        e = np.exp(-2.0 * x)
        t = (1.0 - e) / (1.0 + e)
        h = 2.0 * np.exp(-x) / (1.0 + e)
        d = (h - c)[:, None]
        dd = (s - t * h)[:, None]
        num = np.stack((c * t + s, s * t, s - c * t, s * h + t, 1.0 - c * h, t - s * h), -1)
        dnum = np.stack((c + c * h * h - s * t, c * t + s * h * h, c + s * t - c * h * h,
                         h * h + c * h - s * t * h, s * h + c * t * h, h * h - c * h + s * t * h),
                        -1)
        xp = x[:, None] ** _POWERS
        d_lam = xp * ((_POWERS / x[:, None]) * num / d + (dnum * d - num * dd) / (d * d))
        out[~small] = d_lam / (4.0 * x[:, None] ** 3)
    return out


def clamped_count(lam: np.ndarray, delta_scaled: np.ndarray) -> np.ndarray:
    """Number of the section's clamped–clamped natural frequencies below the trial ω.

    Wittrick–Williams member term: ``Jm = i − ½[1 − (−1)^i sgn Δ]`` with ``i = floor(λ/π)``.
    """
    i = np.floor(np.asarray(lam) / np.pi).astype(np.int64)
    parity = np.where(i % 2 == 0, 1.0, -1.0)
    return i - ((1.0 - parity * np.sign(delta_scaled)) // 2).astype(np.int64)


def section_stiffness_matrices(F: np.ndarray, length_m: np.ndarray,
                               flexural_rigidity: np.ndarray) -> np.ndarray:
    """4×4 dynamic stiffness of each section, DOFs (w1, θ1, w2, θ2), in N/m, N, N·m.

    Args:
        F: stiffness functions, shape ``(..., 6)`` from :func:`stiffness_functions`.
        length_m, flexural_rigidity: broadcastable to ``F.shape[:-1]``.
    """
    L = np.asarray(length_m, dtype=float)
    EI = np.asarray(flexural_rigidity, dtype=float)
    F1, F2, F3, F4, F5, F6 = np.moveaxis(F, -1, 0)
    a = EI / L ** 3
    b = EI / L ** 2
    c = EI / L
    k11, k12, k13, k14 = a * F1, b * F2, -a * F4, b * F5
    k22, k23, k24 = c * F3, -b * F5, c * F6
    k34 = -b * F2
    K = np.stack([
        np.stack([k11, k12, k13, k14], -1),
        np.stack([k12, k22, k23, k24], -1),
        np.stack([k13, k23, k11, k34], -1),
        np.stack([k14, k24, k34, k22], -1),
    ], -2)
    return K


def short_section_matrices(lam: np.ndarray, length_m: np.ndarray, flexural_rigidity: np.ndarray,
                           kind: str) -> np.ndarray:
    """Dynamic stiffness (…, 4, 4) of short sections in rigid-link unknowns.

    A section much shorter than its span is nearly rigid: its entries are ~(span/L)³ larger
    than its neighbours', and in node unknowns the rigid-body part of its motion is a
    difference of huge numbers. Here the child end's unknowns are replaced by the parent's
    carried rigidly (``w_c = w_p + (x_c − x_p)·θ_p``, ``θ_c = θ_p``) plus a deformation ``d``,
    so the huge stiffness acts on ``d`` alone, and the entries are summed from exact series
    where λ < SMALL_LAMBDA (above it, from the closed forms). Unknown order: (parent w, θ,
    deformation w, θ) for ``kind="R"`` (child on the right), (deformation w, θ, parent w, θ)
    for ``kind="L"``. Units as :func:`section_stiffness_matrices`.
    """
    lam = np.asarray(lam, dtype=float)
    L = np.asarray(length_m, dtype=float)
    EI = np.asarray(flexural_rigidity, dtype=float)
    G = _LINK[kind].astype(float)
    small = lam < SMALL_LAMBDA
    with np.errstate(all="ignore"):
        ls = np.minimum(lam, SMALL_LAMBDA)
        zp = (ls ** 4)[..., None] ** np.arange(_SERIES_TERMS)
        kn_small = (zp @ _SHORT_SERIES[kind]) / (zp @ _SERIES[:, 6])[..., None]
        F, _ = stiffness_functions(lam)
        kn = np.einsum("...k,ijk->...ij", F, _KN.astype(float))
        kn_large = np.einsum("ai,...ab,bj->...ij", G, kn, G).reshape(lam.shape + (16,))
    kt = np.where(small[..., None], kn_small, kn_large).reshape(lam.shape + (4, 4))
    # Back from (w, Lθ) to (w, θ): scale θ rows and columns by L.
    P = np.stack([np.ones_like(L), L, np.ones_like(L), L], axis=-1)
    return (EI / L ** 3)[..., None, None] * kt * P[..., :, None] * P[..., None, :]
