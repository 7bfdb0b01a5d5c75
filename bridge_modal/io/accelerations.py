"""Acceleration records from files: ``.npy`` / ``.csv`` arrays (samples × channels) and the
``sensor_msgs/Imu`` topics of an MCAP bag (what ``bridge-modal identify`` reads)."""

from __future__ import annotations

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
        from bridge_modal.io.twin_bag import read_twin_accelerations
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
    if rate_hz is None:
        raise BridgeModalError(f"--rate: required for a {suffix or 'plain'} file")
    try:
        if suffix == ".npy":
            acc = np.load(p, allow_pickle=False)
        elif suffix == ".csv":
            acc = np.loadtxt(p, delimiter=",", ndmin=2)
        else:
            raise BridgeModalError(f"{p}: unknown file type {suffix!r} (use .npy, .csv or "
                                   ".mcap)")
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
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
