"""Covariance-driven stochastic subspace identification (SSI-cov) over a range of model orders.

Output correlations ``R_k = E[y_{t+k} y_tᵀ]`` (k = 0 … 2i, from the FFT, unbiased) of the l
channels fill the block Toeplitz matrix ``T1`` (block (p, q) = R_{i+p−q}, p, q = 0 … i−1) and its
one-lag shift ``T2``. For a linear system driven by white noise, ``T1 = O Γ`` (observability times
reversed controllability), so its SVD ``U S Vᵀ`` gives, for each order n (the first n singular
triplets), the state matrix ``A_n = S_n^{-1/2} U_nᵀ T2 V_n S_n^{-1/2}`` and the output matrix
``C_n`` = the first block row of ``U_n S_n^{1/2}``. One SVD serves every order. The poles are the
eigenvalues μ of A_n: λ = fs·ln μ, frequency |λ|/2π (Hz), damping ratio −Re λ/|λ|; mode shapes
are C_n times the eigenvectors. Only poles with Im λ > 0 are kept (one of each conjugate pair).

Reference: Peeters & De Roeck (1999), *Reference-based stochastic subspace identification for
output-only modal analysis*; the formulation here is theirs with every channel a reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg


@dataclass(frozen=True)
class Poles:
    """The poles of one model order.

    Attributes:
        order: model order n.
        frequency_hz: undamped natural frequencies (Hz).
        damping_ratio: damping ratios (1).
        shapes: complex mode shapes at the channels, (channels, poles), each normalised to
            its largest component (= 1).
    """

    order: int
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    shapes: np.ndarray


def correlations(y: np.ndarray, max_lag: int, mask: np.ndarray | None = None) -> np.ndarray:
    """Unbiased output correlations R_k (k = 0 … max_lag) of ``y`` (samples, channels), as an
    array (max_lag + 1, channels, channels) with R_k[a, b] = mean of y_a(t + k)·y_b(t).

    ``mask`` (per sample, whether it is used): the mean runs over the pairs (t + k, t) whose
    two samples are both used, so a record with gaps — the empty-deck runs of a window, say —
    gives each lag from pairs truly k samples apart (within a run, or across a gap whose length
    is kept), never from the false neighbours that joining the runs would make. A lag no pair
    reaches raises ValueError."""
    n, l = y.shape
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    if mask is not None:
        m = np.asarray(mask, bool).astype(float)
        y = y * m[:, None]
        M = np.fft.rfft(m, n=nfft)
        pairs = np.rint(np.fft.irfft(M * np.conj(M), n=nfft)[:max_lag + 1])
        if np.any(pairs < 1):
            raise ValueError(f"correlations: no pair of used samples {int(np.argmax(pairs < 1))} "
                             f"lags apart")
    else:
        pairs = n - np.arange(max_lag + 1)
    Y = np.fft.rfft(y, n=nfft, axis=0)
    # R_k[a, b] = Σ_t y_a(t+k) y_b(t): the cross-correlation, from the cross spectrum Y_a·Ȳ_b.
    cross = np.fft.irfft(Y[:, :, None] * np.conj(Y[:, None, :]), n=nfft, axis=0)[:max_lag + 1]
    return cross / pairs[:, None, None]


def block_toeplitz(R: np.ndarray, i: int, shift: int = 0) -> np.ndarray:
    """T with block (p, q) = R_{i+p−q+shift}, (i·l, i·l)."""
    l = R.shape[1]
    T = np.empty((i * l, i * l))
    for p in range(i):
        for q in range(i):
            T[p * l:(p + 1) * l, q * l:(q + 1) * l] = R[i + p - q + shift]
    return T


class SubspaceModel:
    """The SVD of one window's correlations, from which poles of any order follow.

    Args:
        R: correlations (``correlations(y, 2·i)``).
        block_rows: i.
        sample_rate_hz: fs of the data (Hz).
    """

    def __init__(self, R: np.ndarray, block_rows: int, sample_rate_hz: float):
        i = block_rows
        if R.shape[0] < 2 * i + 1:
            raise ValueError("correlations: need lags up to 2·block_rows")
        self.channels = R.shape[1]
        self.fs = float(sample_rate_hz)
        T1 = block_toeplitz(R, i)
        T2 = block_toeplitz(R, i, shift=1)
        U, s, Vt = scipy.linalg.svd(T1, full_matrices=False, lapack_driver="gesvd")
        self.singular_values = s
        self._U, self._s = U, s
        self._M = U.T @ T2 @ Vt.T        # every order's A is a leading block of this, scaled
        self.max_order = int(np.count_nonzero(s > s[0] * 1e-12))

    def poles(self, order: int) -> Poles:
        """Poles of model order ``order`` (≤ :attr:`max_order`)."""
        n = int(order)
        r = 1.0 / np.sqrt(self._s[:n])
        A = r[:, None] * self._M[:n, :n] * r[None, :]
        C = self._U[:self.channels, :n] * np.sqrt(self._s[:n])[None, :]
        mu, psi = scipy.linalg.eig(A)
        ok = np.abs(mu) > 0
        mu, psi = mu[ok], psi[:, ok]
        lam = np.log(mu) * self.fs
        keep = lam.imag > 0
        lam, psi = lam[keep], psi[:, keep]
        wn = np.abs(lam)
        phi = C @ psi
        big = phi[np.argmax(np.abs(phi), axis=0), np.arange(phi.shape[1])]
        phi = phi / np.where(big == 0, 1.0, big)[None, :]
        order_idx = np.argsort(wn)
        return Poles(n, wn[order_idx] / (2 * np.pi), (-lam.real / wn)[order_idx],
                     phi[:, order_idx])
