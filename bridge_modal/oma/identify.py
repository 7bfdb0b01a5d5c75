"""Automated operational modal analysis of one window: SSI-cov, stabilisation, clustering,
uncertainty.

1. Pre-processing: the mean of each channel is removed; data sampled far above the band of
   interest are decimated (anti-aliased, ``scipy.signal.decimate``) to about 2.5 × ``f_max_hz``.
2. SSI-cov (``ssi.py``) at every even order from 2 to ``max_order``.
3. Physical and stable poles: ``f_min_hz ≤ f ≤ f_max_hz``, 0 < ζ < ``max_damping``, MPC ≥
   ``min_mpc``; a pole is *stable* when the order below has a pole within ``stab_freq`` in
   frequency, ``stab_damping`` in damping (relative) and with MAC ≥ ``stab_mac``.
4. Clustering: stable poles, sorted by frequency, are joined while the next one lies within
   ``cluster_freq`` (relative) of the cluster's median and has MAC ≥ ``cluster_mac`` with its
   representative; a cluster with poles from at least ``min_share`` of the orders is a mode.
   Its frequency and damping are the cluster's medians; its shape is the shape of the pole
   nearest the median frequency. Of two modes within ``shadow_freq`` of each other with
   MAC ≥ ``cluster_mac``, the one found at fewer orders is dropped (a noise shadow).
5. Uncertainty by batch means: the window is cut into ``blocks`` contiguous blocks, each is
   identified the same way, and each mode's standard deviation is the spread of the blocks'
   matching frequencies over √blocks (the standard error of a mean of independent estimates).
   A mode matched in fewer than three blocks gets NaN.

Everything is deterministic (no random numbers) and takes no time from a clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from bridge_modal.errors import BridgeModalError
from bridge_modal.oma.shapes import mac, mpc, real_shape
from bridge_modal.oma.ssi import SubspaceModel, correlations


#: The most block rows the automatic choice takes.
MAX_BLOCK_ROWS = 100


@dataclass(frozen=True)
class IdentifiedMode:
    """One identified mode.

    Attributes:
        frequency_hz: natural frequency (Hz).
        damping_ratio: damping ratio (1).
        frequency_std_hz: standard deviation of ``frequency_hz`` (Hz; NaN if not estimated).
        damping_std: standard deviation of ``damping_ratio`` (1; NaN if not estimated).
        mpc: modal phase collinearity of the shape (1).
        shape: real mode shape at the channels, largest component +1.
        n_poles: stable poles in the cluster (how many orders found it).
    """

    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float
    damping_std: float
    mpc: float
    shape: tuple[float, ...]
    n_poles: int

    def as_dict(self) -> dict:
        """The JSON form of the CLI: frequency_hz, damping_ratio, frequency_std_hz, mpc, …"""
        return {"frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "frequency_std_hz": self.frequency_std_hz, "damping_std": self.damping_std,
                "mpc": self.mpc, "shape": list(self.shape), "n_poles": self.n_poles}


@dataclass(frozen=True)
class Options:
    """Identification options (see the module doc); frequencies in Hz."""

    f_min_hz: float = 0.3
    f_max_hz: float | None = None
    block_rows: int | None = None
    max_order: int = 60
    max_damping: float = 0.15
    min_mpc: float = 0.7
    stab_freq: float = 0.01
    stab_damping: float = 0.1
    stab_mac: float = 0.95
    cluster_freq: float = 0.01
    cluster_mac: float = 0.9
    min_share: float = 0.5
    shadow_freq: float = 0.1
    blocks: int = 6
    decimate: bool = True


@dataclass
class Stabilisation:
    """The stabilisation diagram of one identification: every physical pole by order, and
    which were stable (for plots)."""

    order: list[int] = field(default_factory=list)
    frequency_hz: list[float] = field(default_factory=list)
    stable: list[bool] = field(default_factory=list)


def _options(sample_rate_hz: float, kw: dict) -> Options:
    names = [f.name for f in fields(Options)]
    unknown = [k for k in kw if k not in names]
    if unknown:
        raise BridgeModalError(f"identify: unknown option {unknown[0]!r} (allowed: "
                               f"{', '.join(names)})")
    o = Options(**kw)
    fmax = o.f_max_hz if o.f_max_hz is not None else 0.4 * sample_rate_hz
    if not (0 < o.f_min_hz < fmax <= 0.5 * sample_rate_hz):
        raise BridgeModalError(f"identify: need 0 < f_min_hz < f_max_hz <= fs/2, got "
                               f"{o.f_min_hz!r}, {fmax!r} (fs {sample_rate_hz:g} Hz)")
    if isinstance(o.max_order, bool) or not isinstance(o.max_order, int) or o.max_order < 2:
        raise BridgeModalError(f"identify: max_order: expected an integer >= 2, got "
                               f"{o.max_order!r}")
    return replace(o, f_max_hz=fmax)


def _prepare(acc: np.ndarray, fs: float, o: Options) -> tuple[np.ndarray, float]:
    y = np.asarray(acc, float)
    y = y - y.mean(axis=0)
    q = int(fs // (2.5 * o.f_max_hz)) if o.decimate else 1
    while q > 1:
        step = min(q, 8)                      # decimate in stages of at most 8 (scipy's advice)
        import scipy.signal       # here, not at import: ~20 MB the monitor node never needs
        y = scipy.signal.decimate(y, step, axis=0, zero_phase=True)
        fs /= step
        q //= step
    return y, fs


def _block_rows(o: Options, fs: float, l: int, n: int) -> int:
    if o.block_rows is not None:
        return int(o.block_rows)
    # Lags covering a period of the lowest mode of interest (shorter lags leave the
    # low modes unstable across orders in traffic), and room for the orders; at most 100
    # block rows (the SVD grows as (channels·rows)³).
    i = max(math.ceil(o.max_order / l) + 1, math.ceil(fs / o.f_min_hz))
    return int(min(i, MAX_BLOCK_ROWS, max(2, n // 20)))


def _physical_stable(model: SubspaceModel, o: Options, diagram: Stabilisation | None
                     ) -> tuple[list[tuple[int, float, float, np.ndarray, float]], int]:
    """Every stable physical pole as (order, f, ζ, shape, mpc), and the number of orders."""
    prev = None
    out = []
    top = min(o.max_order, model.max_order)
    orders = list(range(2, top + 1, 2))
    for n in orders:
        p = model.poles(n)
        m = mpc(p.shapes) if p.shapes.size else np.zeros(0)
        ok = ((p.frequency_hz >= o.f_min_hz) & (p.frequency_hz <= o.f_max_hz)
              & (p.damping_ratio > 0) & (p.damping_ratio < o.max_damping) & (m >= o.min_mpc))
        f, z, phi, mm = p.frequency_hz[ok], p.damping_ratio[ok], p.shapes[:, ok], m[ok]
        stable = np.zeros(f.size, bool)
        if prev is not None and f.size and prev[0].size:
            pf, pz, pphi = prev
            macs = mac(phi, pphi)
            for a in range(f.size):
                df = np.abs(pf - f[a]) / f[a]
                dz = np.abs(pz - z[a]) / z[a]
                stable[a] = bool(np.any((df <= o.stab_freq) & (dz <= o.stab_damping)
                                        & (macs[a] >= o.stab_mac)))
        if diagram is not None:
            diagram.order += [n] * f.size
            diagram.frequency_hz += f.tolist()
            diagram.stable += stable.tolist()
        out += [(n, float(f[a]), float(z[a]), phi[:, a], float(mm[a]))
                for a in np.flatnonzero(stable)]
        prev = (f, z, phi)
    return out, len(orders)


def _clusters(poles, n_orders: int, o: Options) -> list[list]:
    poles = sorted(poles, key=lambda p: p[1])
    clusters: list[list] = []
    for p in poles:
        if clusters:
            c = clusters[-1]
            fmed = float(np.median([q[1] for q in c]))
            if abs(p[1] - fmed) <= o.cluster_freq * fmed and mac(p[3], c[0][3]) >= o.cluster_mac:
                c.append(p)
                continue
        clusters.append([p])
    need = max(3, int(math.ceil(o.min_share * n_orders)))
    # One pole per order in a mode: duplicates from one order mean two modes merged, so keep
    # the clusters by the number of distinct orders that found them.
    kept = [c for c in clusters if len({q[0] for q in c}) >= need]
    # Two clusters a few per cent apart with the same shape are one mode and a noise shadow
    # of it (high orders fit the noise next to a strong mode): keep the better-supported one.
    kept.sort(key=lambda c: -len({q[0] for q in c}))
    out: list[list] = []
    for c in kept:
        fc = float(np.median([q[1] for q in c]))
        if all(abs(fc / float(np.median([q[1] for q in d])) - 1) > o.shadow_freq
               or mac(c[0][3], d[0][3]) < o.cluster_mac for d in out):
            out.append(c)
    return sorted(out, key=lambda c: float(np.median([q[1] for q in c])))


def _modes_of(y: np.ndarray, fs: float, o: Options, i: int,
              diagram: Stabilisation | None = None) -> list[dict]:
    R = correlations(y, 2 * i)
    model = SubspaceModel(R, i, fs)
    poles, n_orders = _physical_stable(model, o, diagram)
    out = []
    for c in _clusters(poles, n_orders, o):
        f = np.array([q[1] for q in c])
        z = np.array([q[2] for q in c])
        k = int(np.argmin(np.abs(f - np.median(f))))
        out.append({"f": float(np.median(f)), "z": float(np.median(z)), "phi": c[k][3],
                    "mpc": c[k][4], "n": len(c)})
    return out


def identify(acc: np.ndarray, sample_rate_hz: float, **options) -> tuple[IdentifiedMode, ...]:
    """The modes of one window of multichannel response (see the module doc).

    Args:
        acc: response, (samples, channels) — accelerations in any consistent unit.
        sample_rate_hz: sample rate (Hz).
        options: fields of :class:`Options` (``f_min_hz``, ``f_max_hz``, ``max_order``, …).

    Returns:
        The identified modes, ascending in frequency.
    """
    modes, _ = identify_with_diagram(acc, sample_rate_hz, **options)
    return modes


def identify_with_diagram(acc: np.ndarray, sample_rate_hz: float, **options
                          ) -> tuple[tuple[IdentifiedMode, ...], Stabilisation]:
    """:func:`identify`, and the stabilisation diagram."""
    a = np.asarray(acc, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 100:
        raise BridgeModalError(f"identify: acc: expected (samples ≥ 100, channels), got shape "
                               f"{a.shape}")
    if not np.all(np.isfinite(a)):
        bad = sorted(set(np.nonzero(~np.isfinite(a))[1].tolist()))
        raise BridgeModalError(f"identify: acc: channel(s) {bad} hold NaN or inf")
    fs = float(sample_rate_hz)
    if not (math.isfinite(fs) and fs > 0):
        raise BridgeModalError(f"identify: sample_rate_hz: must be > 0, got {sample_rate_hz!r}")
    silent = [j for j in range(a.shape[1]) if np.ptp(a[:, j]) == 0]
    if silent:
        raise BridgeModalError(f"identify: acc: channel(s) {silent} are constant (silent)")
    o = _options(fs, options)
    y, fs2 = _prepare(a, fs, o)
    o = replace(o, f_max_hz=min(o.f_max_hz, 0.45 * fs2))
    i = _block_rows(o, fs2, y.shape[1], y.shape[0])
    diagram = Stabilisation()
    main = _modes_of(y, fs2, o, i, diagram)
    # Batch means: the same identification on each of `blocks` parts of the window.
    per_block: list[list[dict]] = []
    nb = int(o.blocks)
    if nb >= 3 and y.shape[0] // nb > 20 * i:
        for part in np.array_split(y, nb, axis=0):
            per_block.append(_modes_of(part - part.mean(axis=0), fs2, o, i))
    out = []
    for m in main:
        fb, zb = [], []
        for modes in per_block:
            best = None
            for c in modes:
                if abs(c["f"] - m["f"]) <= 0.05 * m["f"] and mac(c["phi"], m["phi"]) >= 0.8:
                    if best is None or abs(c["f"] - m["f"]) < abs(best["f"] - m["f"]):
                        best = c
            if best is not None:
                fb.append(best["f"])
                zb.append(best["z"])
        fstd = float(np.std(fb, ddof=1) / math.sqrt(len(fb))) if len(fb) >= 3 else math.nan
        zstd = float(np.std(zb, ddof=1) / math.sqrt(len(zb))) if len(zb) >= 3 else math.nan
        out.append(IdentifiedMode(m["f"], m["z"], fstd, zstd, float(m["mpc"]),
                                  tuple(float(v) for v in real_shape(m["phi"])), int(m["n"])))
    return tuple(sorted(out, key=lambda md: md.frequency_hz)), diagram
