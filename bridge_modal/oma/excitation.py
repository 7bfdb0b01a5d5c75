"""How strongly the deck was vibrating, block by block, over an identification window.

Under traffic the bridge rings hardest while heavy vehicles are on it, which is also when its
frequencies are lowest (their mass, at mid-span, lowers mode 1 by several per cent for a few
seconds). Operational modal analysis weights each moment of the window by the response it saw,
so the frequency it returns is close to the *response-energy-weighted* mean of the
instantaneous loaded frequency, not to its time mean: on the twin, a 10-minute window of
flowing traffic identifies mode 1 about 2–3 % below the time mean and within about 1 % of the
energy-weighted one. The identifier therefore publishes this profile with each window, and
the monitor weights its prediction history by it (``monitoring.PredictionHistory.window``).
"""

from __future__ import annotations

import numpy as np

#: Length of one block of the profile (s): shorter than a vehicle's crossing.
BLOCK_S = 1.0


def excitation_profile(acc: np.ndarray, sample_rate_hz: float, *, f_min_hz: float,
                       f_max_hz: float, block_s: float = BLOCK_S) -> np.ndarray:
    """Mean square of the response in the identification band, summed over channels, per
    block of ``block_s`` seconds from the window's start ((m/s²)² for accelerations;
    ``acc`` is (samples, channels) at ``sample_rate_hz``). A last partial block is averaged
    over what it has."""
    a = np.asarray(acc, float)
    if a.ndim == 1:
        a = a[:, None]
    fs = float(sample_rate_hz)
    hi = min(f_max_hz, 0.45 * fs)
    lo = min(max(f_min_hz, 1e-3), 0.5 * hi)
    from scipy import signal      # here, not at import: ~20 MB the monitor node never needs
    sos = signal.butter(4, (lo, hi), btype="band", fs=fs, output="sos")
    pad = min(a.shape[0] - 1, 3 * int(fs / lo) + 1)
    band = signal.sosfiltfilt(sos, a - a.mean(axis=0), axis=0, padlen=max(0, pad))
    e = np.sum(band ** 2, axis=1)
    n = max(1, int(round(block_s * fs)))
    starts = np.arange(0, e.size, n)
    return np.add.reduceat(e, starts) / np.diff(np.append(starts, e.size))
