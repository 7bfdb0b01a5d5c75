"""Automated operational modal analysis of one window: SSI-cov in frequency bands,
stabilisation, clustering, model-guided selection, uncertainty.

1. **Bands.** The analysis band [``f_min_hz``, ``f_max_hz``] (default 0.3 Hz … 0.4·fs) is cut
   into overlapping sub-bands one ``band_ratio`` (2) wide, each starting ``band_step`` (1.6)
   above the last. With a model (:class:`Guide`) the band is the predicted modes' range,
   widened by twice the tolerance on each side. One SSI over a band a decade wide needs lags
   long enough for its lowest mode and orders high enough for all of them at once: with the
   defaults of a single band, the lowest modes of long spans and the modes a few per cent apart
   were lost (``docs/oma.md``). A sub-band holds a handful of modes, so a modest order
   suffices and its lags can be sized to its own lowest frequency.
2. **Pre-processing per band**: mean removed; band-passed (Butterworth, order 4, zero phase)
   from the band's bottom / 1.2 to its top × 1.2, so the SSI spends no order on modes outside
   the band, and decimated to at least 4 × the band's top (the filter is −64 dB at 2.5 × its
   top edge). With ``use`` (the samples to identify from, e.g. the empty-deck runs) the
   record is filtered whole and only the used samples enter the correlations, each lag from
   the pairs of used samples truly that far apart (``ssi.correlations``); the blocks of step 7 hold equal shares
   of the used samples.
3. **SSI-cov** (``ssi.py``) at every even order from 2 to the band's order. Block rows: three
   periods of the band's lowest frequency (``block_rows`` overrides), at most 400 rows ×
   channels, at least enough for the order. With a model the rows grow until the two closest
   predicted modes in the band are resolved. (Fewer orders where the model predicts few modes
   lost modes on the twin bags: vehicles and noise take their share of a model's poles.)
4. **Physical and stable poles**: in the band, 0 < ζ < ``max_damping``, MPC ≥ ``min_mpc``; a pole
   is *stable* when the order below has a pole within ``stab_freq`` in frequency,
   ``stab_damping`` in damping (relative) and with MAC ≥ ``stab_mac``.
5. **Clustering**: stable poles, sorted by frequency, are joined while the next one lies within
   ``cluster_freq`` (relative) of the cluster's median and has MAC ≥ ``cluster_mac`` with its
   first pole. Its *support* is the share of the band's orders that found it. Frequency and
   damping are the cluster's medians; its shape is that of the pole nearest the median. Of two
   clusters within ``shadow_freq`` with MAC ≥ ``cluster_mac``, the less supported is a noise
   shadow and dropped. Each band contributes the modes in its *core* (the overlaps with its
   neighbours split at their geometric middle): near a band's edges its filter tilts the
   spectrum, and a mode blurred by traffic is pulled towards the band's middle.
6. **Selection.** Without a model, a cluster is a mode when its support is at least
   ``min_share``. With a model, each predicted mode takes the best cluster within the
   tolerance and with MAC ≥ ``min_mac`` against its predicted shape, even a weakly excited one
   (support ≥ ``weak_share``); each mode then carries its bare-mode number and that MAC.
   Clusters that match no predicted mode are kept only with the full support (vehicle modes,
   modes beyond the model) and carry ``bare_mode`` None.
7. **Uncertainty by batch means**: in each band the window is cut into ``blocks`` (6)
   contiguous blocks — fewer, down to three, when a block would hold less than ten times the
   band's block rows — each is identified the same way, and each mode's standard deviation is
   the spread of the blocks' matching frequencies over √blocks (the standard error of a mean
   of independent estimates). When fewer than three blocks find the mode, or the window is too
   short for three blocks, the standard deviation is NaN and ``frequency_std_reason`` says
   why.

``bands="single"`` runs one SSI over the whole band with the given ``block_rows`` and
``max_order`` (the classic form, as koma-python's ``covssi``; the tests compare the two).

Everything is deterministic (no random numbers) and takes no time from a clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
import numpy as np

from bridge_modal.errors import BridgeModalError
from bridge_modal.oma.shapes import mac, mpc, real_shape
from bridge_modal.oma.ssi import SubspaceModel, correlations


#: The most block rows × channels an automatic choice takes (the SVD grows as its cube).
MAX_ROWS_X_CHANNELS = 400
#: A block of the batch-means uncertainty holds at least this many times the block rows.
BLOCK_ROWS_FACTOR = 10
#: The most block rows of the single-band form's automatic choice.
MAX_BLOCK_ROWS = 100


@dataclass(frozen=True)
class IdentifiedMode:
    """One identified mode.

    Attributes:
        frequency_hz: natural frequency (Hz).
        damping_ratio: damping ratio (1).
        frequency_std_hz: standard deviation of ``frequency_hz`` (Hz; NaN if not estimated,
            with the reason in ``frequency_std_reason``).
        damping_std: standard deviation of ``damping_ratio`` (1; NaN if not estimated).
        mpc: modal phase collinearity of the shape (1).
        shape: real mode shape at the channels, largest component +1.
        n_poles: stable poles in the cluster (how many orders found it).
        bare_mode: the predicted (bare) mode it is the counterpart of, 1-based (None: no
            model, or it matched no predicted mode).
        mac: MAC between its shape and that mode's predicted shape (NaN: none).
        support: share of its band's model orders that found it (1).
        frequency_std_reason: why ``frequency_std_hz`` is NaN ("" when it is a number).
    """

    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float
    damping_std: float
    mpc: float
    shape: tuple[float, ...]
    n_poles: int
    bare_mode: int | None = None
    mac: float = math.nan
    support: float = math.nan
    frequency_std_reason: str = ""

    def as_dict(self) -> dict:
        """The JSON form of the CLI: frequency_hz, damping_ratio, frequency_std_hz, mpc, …
        (NaN as null)."""
        def num(v: float) -> float | None:
            return None if isinstance(v, float) and math.isnan(v) else v
        return {"frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "frequency_std_hz": num(self.frequency_std_hz),
                "frequency_std_reason": self.frequency_std_reason or None,
                "damping_std": num(self.damping_std), "mpc": self.mpc,
                "shape": list(self.shape), "n_poles": self.n_poles,
                "support": num(self.support), "bare_mode": self.bare_mode,
                "mac": num(self.mac)}


@dataclass(frozen=True)
class Guide:
    """What a model predicts at the sensors, to guide an identification.

    Attributes:
        frequencies_hz: the expected frequency of each predicted mode (Hz), bare mode 1, 2, …
        shapes: each mode's deck shape at the channels, (channels, modes), or None (frequency
            only).
        tolerance: a counterpart lies within this relative distance of the expected frequency
            (1; traffic and damage move a frequency by a few per cent).
        min_mac: a counterpart's shape has at least this MAC with the predicted one.
    """

    frequencies_hz: tuple[float, ...]
    shapes: np.ndarray | None = None
    tolerance: float = 0.08
    min_mac: float = 0.8

    def __post_init__(self) -> None:
        f = np.asarray(self.frequencies_hz, float)
        if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise BridgeModalError(f"guide: frequencies_hz: expected positive Hz, got "
                                   f"{list(self.frequencies_hz)!r}")
        if not 0 < self.tolerance < 0.5:
            raise BridgeModalError(f"guide: tolerance: must lie in (0, 0.5), got "
                                   f"{self.tolerance!r}")
        if self.shapes is not None:
            s = np.asarray(self.shapes, float)
            if s.ndim != 2 or s.shape[1] != f.size or not np.all(np.isfinite(s)):
                raise BridgeModalError(f"guide: shapes: expected (channels, {f.size}) finite "
                                       f"values, got shape {s.shape}")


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
    min_share: float = 0.3
    weak_share: float = 0.12
    shadow_freq: float = 0.1
    blocks: int = 6
    decimate: bool = True
    bands: str = "auto"
    band_ratio: float = 2.0
    band_step: float = 1.6


@dataclass
class Stabilisation:
    """The stabilisation diagram of one identification: every physical pole by order and band,
    which were stable, and the modes selected (for plots)."""

    order: list[int] = field(default_factory=list)
    frequency_hz: list[float] = field(default_factory=list)
    stable: list[bool] = field(default_factory=list)
    band: list[int] = field(default_factory=list)
    bands_hz: list[tuple[float, float]] = field(default_factory=list)
    selected_hz: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class _Band:
    """One sub-band's analysis plan."""

    lo: float
    hi: float
    q: int                 # decimation factor
    rows: int
    order: int
    filtered: bool         # band-passed (sub-bands) or only decimated (the single band)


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
    if o.bands not in ("auto", "single"):
        raise BridgeModalError(f"identify: bands: expected 'auto' or 'single', got "
                               f"{o.bands!r}")
    if not (o.band_ratio > 1.2 and 1.0 < o.band_step <= o.band_ratio):
        raise BridgeModalError(f"identify: band_ratio/band_step: need band_ratio > 1.2 and "
                               f"1 < band_step <= band_ratio, got {o.band_ratio!r}, "
                               f"{o.band_step!r}")
    return replace(o, f_max_hz=fmax)


# --- the plan: which bands, at which rate, with how many rows and orders --------------------

def _stages(q: int) -> list[int]:
    """Decimation stages of at most 8 each (scipy's advice for its IIR filter) whose product
    is at most ``q``."""
    out = []
    while q > 1:
        out.append(min(q, 8))
        q //= out[-1]
    return out


def _decimation(fs: float, hi: float, o: Options) -> int:
    """The decimation factor of a band-passed band topping at ``hi``: its rate stays at least
    4 × ``hi`` (twice the filter's top edge beyond Nyquist)."""
    return max(1, int(fs // (4.0 * hi))) if o.decimate else 1


def _rows(fs_band: float, lo: float, order: int, channels: int, n: int,
          o: Options, resolve: float | None = None) -> int:
    if o.block_rows is not None:
        return int(o.block_rows)
    # Three periods of the band's lowest frequency; longer where two predicted modes must be
    # told apart (lags spanning ~2 beats of their difference); room for the order.
    i = math.ceil(3.0 * fs_band / lo)
    if resolve is not None:
        i = max(i, math.ceil(2.0 * fs_band / resolve))
    i = max(i, math.ceil(order / channels) + 1)
    return int(max(2, min(i, MAX_ROWS_X_CHANNELS // channels, n // 20)))


def _plan(fs: float, channels: int, n: int, o: Options, guide: Guide | None) -> list[_Band]:
    assert o.f_max_hz is not None
    top = min(o.f_max_hz, 0.45 * fs)
    if o.bands == "single":
        q = math.prod(_stages(int(fs // (2.5 * top)))) if o.decimate else 1
        fsb = fs / q
        top = min(top, 0.45 * fsb)
        i = (int(o.block_rows) if o.block_rows is not None else
             int(min(max(math.ceil(o.max_order / channels) + 1, math.ceil(fsb / o.f_min_hz)),
                     MAX_BLOCK_ROWS, max(2, n // q // 20))))
        return [_Band(o.f_min_hz, top, q, i, o.max_order, False)]
    if guide is not None:
        f = np.sort(np.asarray(guide.frequencies_hz, float))
        lo = max(o.f_min_hz, float(f[0]) / (1 + 2 * guide.tolerance))
        top = min(top, float(f[-1]) * (1 + 2 * guide.tolerance))
    else:
        f, lo = None, o.f_min_hz
    if lo >= top:
        raise BridgeModalError(f"identify: no band left between {lo:g} and {top:g} Hz (fs "
                               f"{fs:g} Hz)")
    edges = []
    while True:
        hi = min(lo * o.band_ratio, top)
        if top / hi < 1.15:          # a last sliver joins the band before it
            hi = top
        edges.append((lo, hi))
        if hi >= top:
            break
        lo *= o.band_step
    bands = []
    for lo, hi in edges:
        q = _decimation(fs, hi, o)
        fsb = fs / q
        resolve = None
        if f is not None:
            inside = f[(f >= lo) & (f <= hi)]
            gaps = np.diff(inside)
            if gaps.size:
                resolve = float(np.min(gaps))
        rows = _rows(fsb, lo, o.max_order, channels, n // q, o, resolve)
        bands.append(_Band(lo, hi, q, rows, min(o.max_order, rows * channels), True))
    return bands


def _band_data(y: np.ndarray, fs: float, b: _Band, use: np.ndarray | None = None
               ) -> tuple[np.ndarray, float, np.ndarray | None]:
    """The window as band ``b`` sees it: band-passed (Butterworth, order 4, zero phase: −64 dB
    at 2.5 × the top edge) around [lo, hi], then every ``b.q``-th sample kept; its rate; and
    which of its samples are used (``use`` decimated alike; None: all). The whole record is
    filtered, gaps included — the filter needs the continuous signal — and the mean removed is
    the used samples'."""
    import scipy.signal       # here, not at import: ~20 MB the monitor node never needs
    if b.filtered:
        top = min(1.2 * b.hi, 0.45 * fs)
        sos = scipy.signal.butter(4, (b.lo / 1.2, top), btype="band", fs=fs, output="sos")
        z = scipy.signal.sosfiltfilt(sos, y, axis=0)[::b.q]
    elif b.q > 1:
        z = y
        for step in _stages(b.q):
            z = scipy.signal.decimate(z, step, axis=0, zero_phase=True)
    else:
        z = y
    u = None if use is None else np.asarray(use, bool)[::b.q][:z.shape[0]]
    return z - (z.mean(axis=0) if u is None else z[u].mean(axis=0)), fs / b.q, u


# --- one band: poles, stable poles, clusters ----------------------------------------------

def _physical_stable(model: SubspaceModel, o: Options, lo: float, hi: float, order: int,
                     diagram: Stabilisation | None, band: int
                     ) -> tuple[list[tuple[int, float, float, np.ndarray, float]], int]:
    """Every stable physical pole as (order, f, ζ, shape, mpc), and the number of orders."""
    prev = None
    out = []
    top = min(order, model.max_order)
    orders = list(range(2, top + 1, 2))
    for n in orders:
        p = model.poles(n)
        m = np.asarray(mpc(p.shapes)) if p.shapes.size else np.zeros(0)
        ok = ((p.frequency_hz >= lo) & (p.frequency_hz <= hi)
              & (p.damping_ratio > 0) & (p.damping_ratio < o.max_damping) & (m >= o.min_mpc))
        f, z, phi, mm = p.frequency_hz[ok], p.damping_ratio[ok], p.shapes[:, ok], m[ok]
        stable = np.zeros(f.size, bool)
        if prev is not None and f.size and prev[0].size:
            pf, pz, pphi = prev
            macs = np.asarray(mac(phi, pphi))
            for a in range(f.size):
                df = np.abs(pf - f[a]) / f[a]
                dz = np.abs(pz - z[a]) / z[a]
                stable[a] = bool(np.any((df <= o.stab_freq) & (dz <= o.stab_damping)
                                        & (macs[a] >= o.stab_mac)))
        if diagram is not None:
            diagram.order += [n] * f.size
            diagram.frequency_hz += f.tolist()
            diagram.stable += stable.tolist()
            diagram.band += [band] * f.size
        out += [(n, float(f[a]), float(z[a]), phi[:, a], float(mm[a]))
                for a in np.flatnonzero(stable)]
        prev = (f, z, phi)
    return out, len(orders)


def _clusters(poles, n_orders: int, o: Options) -> list[dict]:
    """Clusters of stable poles with at least ``weak_share`` support (and 3 orders), shadows
    removed, as dicts f, z, phi, mpc, n (poles), support."""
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
    # One pole per order in a mode: duplicates from one order mean two modes merged, so a
    # cluster's support counts the distinct orders that found it.
    need = max(3, int(math.ceil(min(o.weak_share, o.min_share) * n_orders)))
    kept = [c for c in clusters if len({q[0] for q in c}) >= need]
    # Two clusters a few per cent apart with the same shape are one mode and a noise shadow
    # of it (high orders fit the noise next to a strong mode): keep the better-supported one.
    kept.sort(key=lambda c: -len({q[0] for q in c}))
    chosen: list[list] = []
    for c in kept:
        fc = float(np.median([q[1] for q in c]))
        if all(abs(fc / float(np.median([q[1] for q in d])) - 1) > o.shadow_freq
               or mac(c[0][3], d[0][3]) < o.cluster_mac for d in chosen):
            chosen.append(c)
    out = []
    for c in chosen:
        f = np.array([q[1] for q in c])
        k = int(np.argmin(np.abs(f - np.median(f))))
        out.append({"f": float(np.median(f)), "z": float(np.median([q[2] for q in c])),
                    "phi": c[k][3], "mpc": c[k][4], "n": len(c),
                    "support": len({q[0] for q in c}) / max(1, n_orders)})
    return sorted(out, key=lambda c: c["f"])


def _band_clusters(y: np.ndarray, fs: float, b: _Band, o: Options,
                   diagram: Stabilisation | None = None, band: int = 0,
                   use: np.ndarray | None = None) -> list[dict]:
    try:
        R = correlations(y, 2 * b.rows, use)
    except ValueError:
        return []           # every used run is shorter than this band's lags
    model = SubspaceModel(R, b.rows, fs)
    poles, n_orders = _physical_stable(model, o, b.lo, b.hi, b.order, diagram, band)
    return _clusters(poles, n_orders, o)


def _block_clusters(z: np.ndarray, fs: float, b: _Band, o: Options,
                    use: np.ndarray | None) -> list[dict]:
    """One batch-means block's clusters (none when its used runs are all shorter than the
    band's lags)."""
    return _band_clusters(z - (z.mean(axis=0) if use is None else z[use].mean(axis=0)),
                          fs, b, o, use=use)


def _block_cuts(use: np.ndarray | None, n: int, count: int) -> list[slice]:
    """``count`` contiguous blocks of ``n`` samples holding equal shares of the used ones."""
    if use is None:         # as np.array_split cuts
        sizes = [n // count + 1] * (n % count) + [n // count] * (count - n % count)
        edges = np.concatenate([[0], np.cumsum(sizes)])
    else:
        c = np.cumsum(use)
        edges = np.concatenate([[0], np.searchsorted(c, np.linspace(0, c[-1], count + 1)[1:-1]),
                                [n]])
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def _cores(plan: list[_Band]) -> list[tuple[float, float]]:
    """Each band's core: the part of it nearer its own centre than a neighbour's — the
    overlaps are split at their geometric middle — so that every frequency has one band."""
    cores = []
    for k, b in enumerate(plan):
        lo = b.lo if k == 0 else math.sqrt(b.lo * plan[k - 1].hi)
        hi = b.hi if k == len(plan) - 1 else math.sqrt(plan[k + 1].lo * b.hi)
        cores.append((lo, hi))
    return cores


def _all_clusters(parts: list[tuple[np.ndarray, float, np.ndarray | None]], plan: list[_Band],
                  o: Options, diagram: Stabilisation | None = None) -> list[dict]:
    """The clusters of every band, each taken from the band whose core holds it: near a
    band's edges its filter tilts the spectrum, and a mode blurred by traffic is pulled
    towards the band's middle there."""
    out = []
    for k, (((y, fsb, use), b), (lo, hi)) in enumerate(zip(zip(parts, plan), _cores(plan))):
        for c in _band_clusters(y, fsb, b, o, diagram, k, use):
            if lo <= c["f"] < hi or (k == len(plan) - 1 and c["f"] == hi):
                out.append(c)
    return sorted(out, key=lambda c: c["f"])


# --- selection ------------------------------------------------------------------------------

def _select(clusters: list[dict], o: Options, guide: Guide | None
            ) -> list[tuple[dict, int | None, float]]:
    """The modes: (cluster, bare mode 1-based or None, MAC with its predicted shape)."""
    out: list[tuple[dict, int | None, float]] = []
    if guide is None:
        return [(c, None, math.nan) for c in clusters if c["support"] >= o.min_share]
    f = np.asarray(guide.frequencies_hz, float)
    shapes = None if guide.shapes is None else np.asarray(guide.shapes, float)
    pairs = []
    for j, c in enumerate(clusters):
        if c["support"] < o.weak_share:
            continue
        for k, fk in enumerate(f):
            rel = abs(c["f"] / fk - 1.0)
            if rel > guide.tolerance:
                continue
            m = (float(mac(real_shape(c["phi"]), shapes[:, k])) if shapes is not None
                 else math.nan)
            if shapes is not None and m < guide.min_mac:
                continue
            # Shape agreement first, then nearness, then how firmly the data hold it.
            score = (1.0 if math.isnan(m) else m) * (1.0 - rel / guide.tolerance) \
                * min(1.0, c["support"] / o.min_share)
            pairs.append((score, j, k, m))
    pairs.sort(key=lambda t: -t[0])
    taken_c: dict[int, tuple[int, float]] = {}
    taken_k: set[int] = set()
    for _, j, k, m in pairs:
        if j in taken_c or k in taken_k:
            continue
        taken_c[j] = (k + 1, m)
        taken_k.add(k)
    for j, c in enumerate(clusters):
        if j in taken_c:
            out.append((c, taken_c[j][0], taken_c[j][1]))
        elif c["support"] >= o.min_share:
            out.append((c, None, math.nan))
    return out


def _std(values: list[float], blocks: int, reason_short: str) -> tuple[float, str]:
    if reason_short:
        return math.nan, reason_short
    if len(values) < 3:
        return math.nan, f"found in {len(values)} of {blocks} blocks (3 needed)"
    return float(np.std(values, ddof=1) / math.sqrt(len(values))), ""


def identify(acc: np.ndarray, sample_rate_hz: float, *, guide: Guide | None = None,
             use: np.ndarray | None = None, **options) -> tuple[IdentifiedMode, ...]:
    """The modes of one window of multichannel response (see the module doc).

    Args:
        acc: response, (samples, channels) — accelerations in any consistent unit.
        sample_rate_hz: sample rate (Hz).
        guide: what a model predicts (frequencies and shapes at the channels), or None.
        use: per sample, whether it is identified from (None: all) — the runs when the deck
            was empty, say. The record is filtered whole; the correlations are taken over
            pairs of used samples at their true time lag (``ssi.correlations``), so a gap
            never makes two runs neighbours; a band whose lags no pair reaches finds nothing.
        options: fields of :class:`Options` (``f_min_hz``, ``f_max_hz``, ``max_order``, …).

    Returns:
        The identified modes, ascending in frequency.
    """
    modes, _ = identify_with_diagram(acc, sample_rate_hz, guide=guide, use=use, **options)
    return modes


def _checked(acc: np.ndarray, sample_rate_hz: float) -> tuple[np.ndarray, float]:
    a = np.asarray(acc)
    if np.iscomplexobj(a):
        raise BridgeModalError("identify: acc: complex values (expected real accelerations)")
    a = np.asarray(a, dtype=float)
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
    return a, fs


def identify_with_diagram(acc: np.ndarray, sample_rate_hz: float, *,
                          guide: Guide | None = None, use: np.ndarray | None = None,
                          **options) -> tuple[tuple[IdentifiedMode, ...], Stabilisation]:
    """:func:`identify`, and the stabilisation diagram."""
    a, fs = _checked(acc, sample_rate_hz)
    if use is not None:
        use = np.asarray(use)
        if use.shape != (a.shape[0],) or use.dtype != bool:
            raise BridgeModalError(f"identify: use: expected {a.shape[0]} booleans (one per "
                                   f"sample), got {use.dtype} of shape {use.shape}")
        if use.sum() < 100:
            raise BridgeModalError(f"identify: use: {int(use.sum())} samples used (100 needed)")
    if guide is not None and guide.shapes is not None and \
            np.asarray(guide.shapes).shape[0] != a.shape[1]:
        raise BridgeModalError(f"identify: guide: shapes at {np.asarray(guide.shapes).shape[0]} "
                               f"channel(s), the data have {a.shape[1]}")
    o = _options(fs, options)
    y = a - (a.mean(axis=0) if use is None else a[use].mean(axis=0))
    n_used = y.shape[0] if use is None else int(use.sum())
    plan = _plan(fs, y.shape[1], n_used, o, guide)
    diagram = Stabilisation(bands_hz=[(b.lo, b.hi) for b in plan])
    parts = [_band_data(y, fs, b, use) for b in plan]
    selected = _select(_all_clusters(parts, plan, o, diagram), o, guide)
    # Batch means: the same identification on each of `blocks` parts of the window, band by
    # band. A block must hold at least ten times the band's block rows (its correlations at
    # the longest lag would be noise otherwise); a short window gets fewer blocks (three at
    # least) in the bands whose lags are long.
    nb = int(o.blocks)
    counts = [min(nb, (z.shape[0] if u is None else int(u.sum())) //
                  (BLOCK_ROWS_FACTOR * b.rows)) for (z, _, u), b in zip(parts, plan)]

    def home(f: float) -> int:
        # The band that holds the mode with the most blocks (then the most central one).
        inside = [k for k, b in enumerate(plan) if b.lo <= f <= b.hi] or \
            [int(np.argmin([abs(math.log(f / math.sqrt(b.lo * b.hi))) for b in plan]))]
        return max(inside, key=lambda i: (counts[i], -abs(math.log(
            f / math.sqrt(plan[i].lo * plan[i].hi)))))

    homes = [home(c["f"]) for c, _, _ in selected]
    # Only the bands that hold a selected mode are cut into blocks (most bands hold none).
    blocks: dict[int, list[list[dict]]] = {}
    for k in sorted(set(homes)):
        (z, fsb, u), b = parts[k], plan[k]
        blocks[k] = ([_block_clusters(z[cut], fsb, b, o, None if u is None else u[cut])
                      for cut in _block_cuts(u, z.shape[0], counts[k])]
                     if counts[k] >= 3 else [])
    out = []
    for (c, bare, m), k in zip(selected, homes):
        nbb, per_block = counts[k], blocks[k]
        short = "" if nb >= 3 and nbb >= 3 else (
            f"blocks = {nb} (3 or more needed for an uncertainty)" if nb < 3 else
            f"window too short: a block of {BLOCK_ROWS_FACTOR} × {plan[k].rows} block rows "
            f"fits {max(nbb, 0)} time(s) in the window (3 needed)")
        fb, zb = [], []
        for modes in per_block:
            best = None
            for d in modes:
                if abs(d["f"] - c["f"]) <= 0.05 * c["f"] and mac(d["phi"], c["phi"]) >= 0.8:
                    if best is None or abs(d["f"] - c["f"]) < abs(best["f"] - c["f"]):
                        best = d
            if best is not None:
                fb.append(best["f"])
                zb.append(best["z"])
        nb_used = nbb if nbb >= 3 else nb
        fstd, reason = _std(fb, nb_used, short)
        zstd, _ = _std(zb, nb_used, short)
        out.append(IdentifiedMode(c["f"], c["z"], fstd, zstd, float(c["mpc"]),
                                  tuple(float(v) for v in real_shape(c["phi"])), int(c["n"]),
                                  bare, float(m), float(c["support"]), reason))
    found = tuple(sorted(out, key=lambda md: md.frequency_hz))
    diagram.selected_hz = [md.frequency_hz for md in found]
    return found, diagram
