"""The picture of one identification (``bridge-modal identify … --plot``): the stabilisation
diagram — every physical pole by model order, stable ones filled, each band's orders on its
own rows — over the record's spectrum, the selected modes marked; and the identified shapes at
the sensor positions. matplotlib is imported here only (the nodes never load it)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from bridge_modal.oma.identify import IdentifiedMode, Stabilisation


def plot_identification(acc: np.ndarray, sample_rate_hz: float, diagram: Stabilisation,
                        modes: Sequence[IdentifiedMode], path: str | os.PathLike, *,
                        positions: Sequence[float] | None = None, title: str = "") -> None:
    """Write the stabilisation diagram (top) and the shapes (bottom) of an identification of
    ``acc`` (samples, channels) at ``sample_rate_hz`` (Hz) to ``path`` (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import scipy.signal

    a = np.asarray(acc, float)
    a = a[:, None] if a.ndim == 1 else a
    fig, (ax, axs) = plt.subplots(2, 1, figsize=(9, 7.5), gridspec_kw={"height_ratios": [3, 2]})
    lo = min((b[0] for b in diagram.bands_hz), default=0.0)
    hi = max((b[1] for b in diagram.bands_hz), default=0.5 * sample_rate_hz)
    # The bands' orders stacked: band k's order r is drawn at row offset_k + r.
    bands = sorted(set(diagram.band)) or [0]
    top = {k: max([o for o, b in zip(diagram.order, diagram.band) if b == k], default=0)
           for k in bands}
    offset, acc_rows = {}, 0
    for k in bands:
        offset[k] = acc_rows
        acc_rows += top[k] + 4
    f = np.array(diagram.frequency_hz)
    rows = np.array([offset[b] + o for o, b in zip(diagram.order, diagram.band)], float)
    stable = np.array(diagram.stable, bool)
    if f.size:
        ax.plot(f[~stable], rows[~stable], ".", ms=2, color="0.7", label="pole")
        ax.plot(f[stable], rows[stable], "o", ms=3, mfc="tab:blue", mec="tab:blue",
                label="stable pole")
    for k, m in enumerate(modes, 1):
        colour = "tab:red" if m.bare_mode is not None or math.isnan(m.mac) else "tab:purple"
        ax.axvline(m.frequency_hz, color=colour, lw=1, alpha=0.8)
        ax.text(m.frequency_hz, acc_rows * 1.01, str(k), color=colour, fontsize=7, ha="center",
                va="bottom")
    ax.set_xlim(lo * 0.9, hi * 1.02)
    ax.set_ylim(0, acc_rows * 1.06)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("model order (bands stacked)")
    ax.set_xscale("log")
    # The spectrum behind: channel-mean power spectral density on a second axis.
    nper = int(min(a.shape[0], max(256, 2 ** math.ceil(math.log2(8 * sample_rate_hz / lo)))))
    fw, p = scipy.signal.welch(a - a.mean(axis=0), fs=sample_rate_hz, nperseg=nper, axis=0)
    ax2 = ax.twinx()
    keep = (fw >= lo * 0.9) & (fw <= hi * 1.02)
    ax2.semilogy(fw[keep], p[keep].mean(axis=1), color="k", lw=0.7, alpha=0.5)
    ax2.set_ylabel("PSD ((unit)²/Hz)")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(title or "stabilisation diagram", fontsize=9)
    # Shapes at the sensors.
    x = np.asarray(positions, float) if positions is not None else np.arange(a.shape[1],
                                                                                dtype=float)
    order = np.argsort(x)
    for k, m in enumerate(modes, 1):
        label = f"{k}: {m.frequency_hz:.3f} Hz" + (f" (bare {m.bare_mode}, MAC {m.mac:.2f})"
                                                   if m.bare_mode is not None else "")
        axs.plot(x[order], np.asarray(m.shape)[order], "o-", ms=3, lw=1, label=label)
    axs.axhline(0, color="k", lw=0.5)
    axs.set_xlabel("sensor position (m)" if positions is not None else "channel")
    axs.set_ylabel("shape (largest +1)")
    axs.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
