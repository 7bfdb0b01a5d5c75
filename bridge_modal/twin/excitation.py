"""What makes the twin vibrate besides the vehicles' weight: road roughness and ambient load.

Road roughness follows ISO 8608: a stationary Gaussian profile whose one-sided displacement PSD
is ``Gd(n) = Gd(n0)·(n/n0)^−2`` with n0 = 0.1 cycles/m, over 0.011…2.83 cycles/m, with
``Gd(n0)`` the geometric mean of the class (A: 16e-6 m³, each class four times the one before).
It is made as a sum of cosines with random phases, one profile per lane (vehicles driving
towards +x and towards −x), on a grid fine enough to be interpolated linearly under each wheel.

Ambient load is a set of independent point forces spread evenly along the deck, each Gaussian
white noise band-passed (Butterworth, order 4) to ``band_hz`` with a flat one-sided PSD, made
chunk by chunk with the filter state carried over, so the stream does not depend on the chunk
size. Both are seeded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

#: ISO 8608 reference spatial frequency (cycles/m) and class PSDs at it (m³), geometric means.
N0_CYCLES_M = 0.1
ISO_GD_N0_M3 = {c: 16e-6 * 4 ** i for i, c in enumerate("ABCDEFGH")}
#: The standard's band of spatial frequencies (cycles/m).
N_BAND_CYCLES_M = (0.011, 2.83)
#: Grid spacing of the generated profile (m): ~18 points per shortest wavelength.
ROAD_DX_M = 0.02


@dataclass(frozen=True)
class RoadProfiles:
    """Roughness profiles on a uniform grid: ``values_m[lane, i]`` is the elevation (m) at
    ``x0_m + i·dx_m``; zero outside the grid."""

    x0_m: float
    dx_m: float
    values_m: np.ndarray

    def at(self, lane: np.ndarray, x_m: np.ndarray) -> np.ndarray:
        """Elevation (m) of lane ``lane`` at ``x_m`` (linear interpolation; arrays alike)."""
        u = (np.asarray(x_m, float) - self.x0_m) / self.dx_m
        n = self.values_m.shape[1]
        i = np.clip(np.floor(u).astype(np.int64), 0, n - 2)
        f = u - i
        lane = np.broadcast_to(lane, u.shape)
        v = self.values_m[lane, i] * (1 - f) + self.values_m[lane, i + 1] * f
        return np.where((u >= 0) & (u <= n - 1), v, 0.0)


def road_profiles(iso_class: str, x_min_m: float, x_max_m: float, lanes: int,
                  rng: np.random.Generator) -> RoadProfiles:
    """ISO 8608 profiles of class ``iso_class`` (``"none"``: flat) over [x_min, x_max] (m)."""
    n = int(np.ceil((x_max_m - x_min_m) / ROAD_DX_M)) + 2
    n += n % 2
    if iso_class == "none":
        return RoadProfiles(x_min_m, ROAD_DX_M, np.zeros((lanes, n)))
    gd0 = ISO_GD_N0_M3[iso_class]
    dn = 1.0 / (n * ROAD_DX_M)
    nf = np.arange(n // 2 + 1) * dn
    band = (nf >= N_BAND_CYCLES_M[0]) & (nf <= N_BAND_CYCLES_M[1])
    amp = np.zeros(nf.size)
    amp[band] = np.sqrt(2.0 * gd0 * (nf[band] / N0_CYCLES_M) ** -2 * dn)
    out = np.empty((lanes, n))
    for k in range(lanes):
        phase = rng.uniform(0.0, 2 * np.pi, nf.size)
        # irfft(X)[j] = (1/n)(X0 + 2 Σ Re X_i e^{2πi ij/n}): X_i = (n/2)·A_i·e^{iφ_i} gives
        # Σ A_i cos(2π n_i x_j + φ_i).
        out[k] = np.fft.irfft(0.5 * n * amp * np.exp(1j * phase), n)
    return RoadProfiles(x_min_m, ROAD_DX_M, out)


class AmbientLoad:
    """Band-limited point forces on the deck, generated chunk by chunk.

    Args:
        x_m: positions of the point forces (m).
        psd_n2_per_hz: one-sided force PSD of each (N²/Hz), flat in the band.
        band_hz: (low, high) band edges (Hz).
        end_s: the load stops here (s).
        step_s: the integrator's time step (s).
        rng: the seeded generator.
    """

    def __init__(self, x_m: np.ndarray, psd_n2_per_hz: float, band_hz: tuple[float, float],
                 end_s: float, step_s: float, rng: np.random.Generator):
        self.x_m = np.asarray(x_m, float)
        fs = 1.0 / step_s
        hi = min(band_hz[1], 0.45 * fs)
        self._sos = scipy.signal.butter(4, [band_hz[0], hi], btype="bandpass", fs=fs,
                                        output="sos")
        self._zi = np.zeros((self._sos.shape[0], 2, self.x_m.size))
        # White noise of one-sided PSD P sampled at fs has variance P·fs/2.
        self._sigma = float(np.sqrt(psd_n2_per_hz * fs / 2.0))
        self._end = end_s
        self._dt = step_s
        self._rng = rng

    def forces(self, n0: int, m: int) -> np.ndarray:
        """The point forces (N) at steps ``n0 … n0+m−1``, (m, points); call in step order."""
        white = self._sigma * self._rng.standard_normal((m, self.x_m.size))
        f, self._zi = scipy.signal.sosfilt(self._sos, white, axis=0, zi=self._zi)
        t = (n0 + np.arange(m)) * self._dt
        f[t >= self._end] = 0.0
        return f
