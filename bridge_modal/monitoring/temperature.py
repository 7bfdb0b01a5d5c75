"""Temperature readings (``environment/temperature``, one or more sensors) and the figure the
baseline needs: the deck temperature over an identification window.

A reading is refused, with a reason naming the sensor and the value, when it is not finite or
lies outside the plausible range (a broken Pt100 reads −200 °C or +850 °C; a disconnected
thermocouple reads its cold junction). The window figure is the mean over sensors of each
sensor's mean over the window; a sensor with no reading inside the window contributes its last
reading before it if that is no older than ``timeout_s`` before the window's end, else nothing
(stale). Times are stamps (s) passed in.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from bridge_modal.errors import BridgeModalError

#: Plausible deck temperatures (°C): anything outside is a sensor fault, not weather.
PLAUSIBLE_C = (-60.0, 80.0)
#: Readings kept per sensor (a bound on memory: 1 Hz for 12 hours).
MAX_READINGS = 43_200
#: Readings older than this before a sensor's newest (plus the staleness timeout) are dropped,
#: keeping the last one before that horizon (s): windows are at most two hours long and judged
#: as they end, so a day is ample, and a slow sensor does not fill MAX_READINGS over months.
KEEP_S = 86400.0
#: At most this many distinct sensors are kept (a bound against a flood of frame ids).
MAX_SENSORS = 64


@dataclass(frozen=True)
class WindowTemperature:
    """The temperature of one window.

    Attributes:
        mean_c: mean over the sensors that have data (°C; NaN when none has).
        sensors: how many sensors contributed.
        stale: sensor names whose last reading is older than the timeout.
    """

    mean_c: float
    sensors: int
    stale: tuple[str, ...] = ()


class TemperatureHistory:
    """Readings per sensor (stamp s, °C), bounded in time, count and sensors."""

    def __init__(self, timeout_s: float = 3600.0):
        self.timeout_s = float(timeout_s)
        self._readings: dict[str, deque] = {}

    def add(self, stamp_s: float, value_c: float, sensor: str = "") -> None:
        """Keep one reading; BridgeModalError (nothing kept) if it is not finite or implausible."""
        name = sensor or "temperature"
        if not isinstance(value_c, (int, float)) or not math.isfinite(value_c):
            raise BridgeModalError(f"temperature {name!r}: must be finite, got {value_c!r}")
        lo, hi = PLAUSIBLE_C
        if not lo <= value_c <= hi:
            raise BridgeModalError(f"temperature {name!r}: {value_c:g} °C is outside the "
                                   f"plausible {lo:g}…{hi:g} °C (sensor fault?)")
        if not math.isfinite(stamp_s):
            raise BridgeModalError(f"temperature {name!r}: stamp must be finite, got {stamp_s!r}")
        q = self._readings.get(name)
        if q is None:
            if len(self._readings) >= MAX_SENSORS:
                raise BridgeModalError(f"temperature {name!r}: more than {MAX_SENSORS} sensors")
            q = self._readings[name] = deque(maxlen=MAX_READINGS)
        if q and stamp_s < q[-1][0]:
            raise BridgeModalError(f"temperature {name!r}: stamp {stamp_s:.9f} s is older than "
                                   f"the last reading's ({q[-1][0]:.9f} s)")
        q.append((float(stamp_s), float(value_c)))
        horizon = float(stamp_s) - KEEP_S - self.timeout_s
        while len(q) >= 2 and q[1][0] <= horizon:
            q.popleft()

    def with_timeout(self, timeout_s: float) -> "TemperatureHistory":
        """The same readings under another staleness timeout (s)."""
        new = TemperatureHistory(timeout_s)
        new._readings = self._readings
        return new

    def __len__(self) -> int:
        """Readings kept, all sensors."""
        return sum(len(q) for q in self._readings.values())

    @property
    def sensors(self) -> tuple[str, ...]:
        """Names of the sensors heard from."""
        return tuple(self._readings)

    def window(self, start_s: float, end_s: float) -> WindowTemperature:
        """The window [start_s, end_s]'s temperature (see the module doc)."""
        means, stale = [], []
        for name, q in self._readings.items():
            inside = [c for t, c in q if start_s <= t <= end_s]
            if inside:
                means.append(sum(inside) / len(inside))
                continue
            before = [(t, c) for t, c in q if t < start_s]
            if before and end_s - before[-1][0] <= self.timeout_s:
                means.append(before[-1][1])
            else:
                stale.append(name)
        mean = sum(means) / len(means) if means else math.nan
        return WindowTemperature(mean, len(means), tuple(stale))
