"""Mode-shape indicators: modal assurance criterion (MAC) and modal phase collinearity (MPC)."""

from __future__ import annotations

import numpy as np


def mac(a: np.ndarray, b: np.ndarray) -> float | np.ndarray:
    """MAC between the columns of ``a`` (channels, m) and ``b`` (channels, n): |aᴴb|² /
    ((aᴴa)(bᴴb)), (m, n), 1 for collinear shapes. 1-D inputs give a scalar."""
    A = np.atleast_2d(np.asarray(a).T).T if np.ndim(a) == 1 else np.asarray(a)
    B = np.atleast_2d(np.asarray(b).T).T if np.ndim(b) == 1 else np.asarray(b)
    num = np.abs(A.conj().T @ B) ** 2
    den = np.outer(np.sum(np.abs(A) ** 2, axis=0), np.sum(np.abs(B) ** 2, axis=0))
    out = num / np.where(den == 0, 1.0, den)
    return float(out[0, 0]) if np.ndim(a) == 1 and np.ndim(b) == 1 else out


def mpc(phi: np.ndarray) -> float | np.ndarray:
    """Modal phase collinearity (Pappa et al.) of each column of ``phi`` (channels, n): 1 when
    every component has the same phase (a real, classically damped mode), 0 when the phases
    are spread evenly. A 1-D input gives a scalar."""
    P = phi[:, None] if np.ndim(phi) == 1 else phi
    re, im = P.real, P.imag
    sxx = np.sum(re * re, axis=0)
    syy = np.sum(im * im, axis=0)
    sxy = np.sum(re * im, axis=0)
    # Eigenvalues of [[sxx, sxy], [sxy, syy]]: their normalised difference, squared.
    tr = sxx + syy
    disc = np.sqrt(np.maximum((sxx - syy) ** 2 + 4 * sxy ** 2, 0.0))
    out = np.where(tr > 0, (disc / np.where(tr > 0, tr, 1.0)) ** 2, 0.0)
    return float(out[0]) if np.ndim(phi) == 1 else out


def real_shape(phi: np.ndarray) -> np.ndarray:
    """The real mode shape closest to a complex one: rotated to its principal direction,
    normalised to a largest component of +1."""
    v = np.asarray(phi, complex)
    # The angle that maximises the real part's norm (principal axis of the points re + i·im).
    theta = 0.5 * np.angle(np.sum(v * v))
    r = (v * np.exp(-1j * theta)).real
    k = int(np.argmax(np.abs(r)))
    return r / r[k] if r[k] != 0 else r
