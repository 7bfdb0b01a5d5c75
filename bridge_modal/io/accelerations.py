"""Acceleration records from files: ``.npy`` / ``.csv`` arrays (samples × channels), MATLAB
``.mat`` files and the ``sensor_msgs/Imu`` topics of an MCAP bag (what ``bridge-modal
identify`` reads).

A ``.mat`` file (MATLAB v5–v7.2, via scipy) holds one two-dimensional numeric array — or
several, one of them named ``acc``, ``data``, ``y`` or ``x`` — taken as samples × channels, or
transposed when it has more columns than rows (MATLAB code often stores channels × samples);
a scalar named ``fs``, ``Fs``, ``sample_rate`` or ``rate`` gives the sample rate (Hz) when
``--rate`` is not given."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from bridge_modal.errors import BridgeModalError


def load_accelerations(path: str | Path, rate_hz: float | None
                       ) -> tuple[np.ndarray, float, list[str]]:
    """(acc (samples, channels), sample rate Hz, channel names) from ``path``. Arrays need
    ``rate_hz``; a bag's rate comes from its stamps (``rate_hz``, if given, must agree)."""
    p = Path(path)
    if not p.exists():
        raise BridgeModalError(f"{p}: no such file")
    suffix = p.suffix.lower()
    if suffix == ".mcap":
        t, names, acc = read_twin_accelerations(p)
        if not names:
            raise BridgeModalError(f"{p}: no sensor_msgs/Imu topics")
        if t.size < 2:
            raise BridgeModalError(f"{p}: fewer than two Imu samples")
        dt = np.diff(t)
        rate = float(1.0 / np.median(dt))
        if np.any(np.abs(dt - 1.0 / rate) > 0.5 / rate):
            raise BridgeModalError(f"{p}: the Imu stamps are not evenly spaced (gaps or jitter "
                                   f"of more than half a sample at {rate:g} Hz)")
        if rate_hz is not None and abs(rate_hz / rate - 1) > 1e-3:
            raise BridgeModalError(f"--rate: {rate_hz:g} Hz disagrees with the bag's stamps "
                                   f"({rate:g} Hz)")
        return acc, rate, names
    if suffix == ".mat":
        acc, rate = _load_mat(p, rate_hz)
        return acc, rate, [f"channel {j}" for j in range(acc.shape[1])]
    if rate_hz is None:
        raise BridgeModalError(f"--rate: required for a {suffix or 'plain'} file")
    try:
        if suffix == ".npy":
            # Mapped, not read: a header that claims more samples than the file holds is an
            # error here, before any allocation of what it claims.
            acc = np.load(p, mmap_mode="r", allow_pickle=False)
            if np.iscomplexobj(acc):
                raise BridgeModalError(f"{p}: complex values ({acc.dtype}); expected real "
                                       "accelerations")
            if not (np.issubdtype(acc.dtype, np.number) or acc.dtype == np.bool_):
                raise BridgeModalError(f"{p}: not numeric ({acc.dtype})")
        elif suffix == ".csv":
            import warnings
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")      # an empty file: said below, in one line
                acc = np.loadtxt(p, delimiter=",", ndmin=2)
            if acc.size == 0:
                raise BridgeModalError(f"{p}: no rows")
        else:
            raise BridgeModalError(f"{p}: unknown file type {suffix!r} (use .npy, .csv, .mat "
                                   "or .mcap)")
    except BridgeModalError:
        raise
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if "mmap length" in first:
            first = (f"its header claims more data than the file's {p.stat().st_size} bytes "
                     "hold (cut short?)")
        raise BridgeModalError(f"{p}: not a numeric table: {first}") from None
    except OSError as exc:
        raise BridgeModalError(f"{p}: cannot read ({exc})") from None
    acc = np.asarray(acc, dtype=float)
    if acc.ndim == 1:
        acc = acc[:, None]
    if acc.ndim != 2:
        raise BridgeModalError(f"{p}: expected a (samples, channels) table, got shape "
                               f"{acc.shape}")
    return acc, float(rate_hz), [f"channel {j}" for j in range(acc.shape[1])]


_MAT_NAMES = ("acc", "data", "y", "x")
_MAT_RATES = ("fs", "Fs", "sample_rate", "rate")


def _load_mat(p: Path, rate_hz: float | None) -> tuple[np.ndarray, float]:
    import scipy.io
    try:
        data = scipy.io.loadmat(p)
    except NotImplementedError:
        raise BridgeModalError(f"{p}: a MATLAB v7.3 (HDF5) file; save it with -v7 or as .npy"
                               ) from None
    except (ValueError, OSError, TypeError) as exc:
        raise BridgeModalError(f"{p}: not a readable .mat file ({exc})") from None
    arrays = {k: v for k, v in data.items() if not k.startswith("__") and
              isinstance(v, np.ndarray) and v.ndim == 2 and min(v.shape) >= 1 and
              max(v.shape) >= 100 and np.issubdtype(v.dtype, np.number)}
    if not arrays:
        raise BridgeModalError(f"{p}: no two-dimensional numeric array of 100 samples or more")
    named = [k for k in _MAT_NAMES if k in arrays]
    if len(arrays) > 1 and not named:
        raise BridgeModalError(f"{p}: several arrays ({', '.join(sorted(arrays))}); name the "
                               f"accelerations one of {', '.join(_MAT_NAMES)}")
    acc = np.asarray(arrays[named[0] if named else next(iter(arrays))], dtype=float)
    if acc.shape[1] > acc.shape[0]:
        acc = acc.T
    rate = rate_hz
    if rate is None:
        for k in _MAT_RATES:
            v = data.get(k)
            if isinstance(v, np.ndarray) and v.size == 1 and np.issubdtype(v.dtype, np.number):
                rate = float(v.ravel()[0])
                break
        if rate is None:
            raise BridgeModalError(f"--rate: required ({p} holds no scalar "
                                   f"{'/'.join(_MAT_RATES)})")
        if not (np.isfinite(rate) and rate > 0):
            raise BridgeModalError(f"{p}: sample rate {rate!r} is not a positive number")
    return acc, float(rate)


def recorded_positions(path: str | Path, channels: list[str]) -> list[float] | None:
    """Where the channels of a bag stand (m from the deck's left end), from its
    ``bridge_modal`` metadata (a twin bag's ``sensors``); None when not recorded."""
    if Path(path).suffix.lower() != ".mcap":
        return None
    from bridge_modal.io.recording import recording_facts, sensor_name
    pos = recording_facts([path])["positions_m"]
    if not pos:
        return None
    names = [sensor_name(c) or c for c in channels]
    return [float(pos[n]) for n in names] if all(n in pos for n in names) else None


def read_twin_accelerations(path: str | os.PathLike) -> tuple[np.ndarray, list[str],
                                                               np.ndarray]:
    """Every ``sensor_msgs/Imu`` topic of a bag as (t_s (n,), topic names, z-acceleration
    (n, topics) m/s²), the samples of each topic in stamp order; topics must have equal counts
    (the first ``min`` samples of each are kept otherwise)."""
    from bridge_modal.io.bag import read_bag
    series: dict[str, list[tuple[int, float]]] = {}
    for m in read_bag(path):
        if m.type_name == "sensor_msgs/msg/Imu":
            st = m.message.header.stamp
            series.setdefault(m.topic, []).append(
                (st.sec * 10**9 + st.nanosec, m.message.linear_acceleration.z))
    names = sorted(series)
    if not names:
        return np.zeros(0), [], np.zeros((0, 0))
    count = min(len(series[s]) for s in names)
    cols = [sorted(series[s])[:count] for s in names]
    t_ns = np.array([c[0] for c in cols[0]], dtype=np.int64)
    acc = np.array([[c[1] for c in col] for col in cols]).T
    t_s = (t_ns - t_ns[0]) / 1e9 if count else np.zeros(0)
    return t_s, names, acc
