"""What changes the bridge's stiffness during a run: temperature and damage.

Temperature scales the flexural rigidity of the whole deck (Young's modulus of concrete and of
asphalt falls as it warms; bearings stiffen below freezing)::

    EI(T) = EI_ref · (1 + α·(T − T_ref) + α_f·max(0, T_f − T))

with ``α`` (1/°C, negative: warmer is softer) and an optional freezing hinge (``α_f`` per degree
below ``T_f``). ``T(t)`` is a constant, a daily plus seasonal schedule, or a series (linear
interpolation). Damage is a loss of EI over a stretch of one span, as a step or a ramp in time.
Both are pure functions of the time passed in (s from the start of the run).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from bridge_modal.core.model import Bridge
from bridge_modal.errors import BridgeModalError
from bridge_modal.twin.checks import MAX_ALPHA_PER_C, as_mapping, check_keys, number

SECONDS_PER_DAY = 86400.0
DAYS_PER_YEAR = 365.25

#: Default temperature coefficient of EI (1/°C): about −0.1 %/°C in frequency, typical of
#: concrete decks.
DEFAULT_ALPHA_PER_C = -2.0e-3


@dataclass(frozen=True)
class TemperatureModel:
    """T(t) and its effect on EI.

    Attributes:
        reference_c: T_ref (°C), where EI is the bridge's nominal value.
        alpha_per_c: α (1/°C).
        freezing_c: T_f (°C) of the freezing hinge.
        freezing_alpha_per_c: α_f (1/°C of frost; ≥ 0 stiffens below T_f).
        mean_c: the schedule's mean (°C).
        daily_amplitude_c: half the day's swing (°C), warmest at ``warmest_hour``.
        seasonal_amplitude_c: half the year's swing (°C), warmest on ``warmest_day``.
        start_day_of_year: day of the year at t = 0 (1 = 1 January, fractional allowed).
        warmest_hour: hour of the daily maximum (local solar time).
        warmest_day: day of the yearly maximum.
        series_t_s, series_c: a measured series (s, °C); when given it replaces the schedule.
    """

    reference_c: float = 15.0
    alpha_per_c: float = DEFAULT_ALPHA_PER_C
    freezing_c: float = 0.0
    freezing_alpha_per_c: float = 0.0
    mean_c: float = 15.0
    daily_amplitude_c: float = 0.0
    seasonal_amplitude_c: float = 0.0
    start_day_of_year: float = 1.0
    warmest_hour: float = 15.0
    warmest_day: float = 200.0
    series_t_s: tuple[float, ...] = ()
    series_c: tuple[float, ...] = ()

    KEYS = ("reference_c", "alpha_per_c", "freezing_c", "freezing_alpha_per_c", "mean_c",
            "daily_amplitude_c", "seasonal_amplitude_c", "start_day_of_year", "warmest_hour",
            "warmest_day", "series")

    @classmethod
    def from_value(cls, value: Any) -> "TemperatureModel":
        """From a run file's ``temperature``: absent (15 °C), a number (°C, constant), or a
        mapping of the attribute names, with ``series: {t_s: [...], temperature_c: [...]}``."""
        if value is None:
            return cls()
        if not isinstance(value, Mapping):
            t = number("temperature", value)
            return cls(mean_c=t, reference_c=t)
        check_keys(value, cls.KEYS, (), "temperature")
        kw: dict[str, Any] = {k: number(f"temperature: {k}", v) for k, v in value.items()
                              if k != "series"}
        for k in ("alpha_per_c", "freezing_alpha_per_c"):
            if abs(kw.get(k, 0.0)) > MAX_ALPHA_PER_C:
                raise BridgeModalError(f"temperature: {k}: |{kw[k]:g}| per °C is beyond "
                                       f"{MAX_ALPHA_PER_C:g} (real decks: about −0.002)")
        if "reference_c" not in kw:
            kw["reference_c"] = kw.get("mean_c", 15.0)
        if kw.get("daily_amplitude_c", 0.0) < 0 or kw.get("seasonal_amplitude_c", 0.0) < 0:
            raise BridgeModalError("temperature: amplitudes must be >= 0, got "
                                   f"{kw.get('daily_amplitude_c')!r}, "
                                   f"{kw.get('seasonal_amplitude_c')!r}")
        if "series" in value:
            s = value["series"]
            if not isinstance(s, Mapping) or set(s) != {"t_s", "temperature_c"}:
                raise BridgeModalError("temperature: series: expected {t_s: [...], "
                                       f"temperature_c: [...]}}, got {s!r}")
            ts = [number(f"temperature: series: t_s[{i}]", x) for i, x in enumerate(s["t_s"])]
            cs = [number(f"temperature: series: temperature_c[{i}]", x)
                  for i, x in enumerate(s["temperature_c"])]
            if len(ts) != len(cs) or not ts:
                raise BridgeModalError("temperature: series: t_s and temperature_c must have "
                                       f"the same non-zero length, got {len(ts)} and {len(cs)}")
            if any(b <= a for a, b in zip(ts, ts[1:])):
                raise BridgeModalError("temperature: series: t_s must increase, got "
                                       f"{s['t_s']!r}")
            kw["series_t_s"], kw["series_c"] = tuple(ts), tuple(cs)
        model = cls(**kw)
        scale = model.stiffness_scale(model.temperature_c(np.array([0.0])))
        if not scale[0] > 0:
            raise BridgeModalError("temperature: EI(T) must stay positive")
        return model

    def temperature_c(self, t_s: np.ndarray) -> np.ndarray:
        """Deck temperature (°C) at times ``t_s`` (s from the start of the run)."""
        t = np.asarray(t_s, float)
        if self.series_t_s:
            return np.interp(t, self.series_t_s, self.series_c)
        day = self.start_day_of_year + t / SECONDS_PER_DAY
        hour = (day % 1.0) * 24.0
        return (self.mean_c
                + self.seasonal_amplitude_c * np.cos(2 * np.pi * (day - self.warmest_day)
                                                     / DAYS_PER_YEAR)
                + self.daily_amplitude_c * np.cos(2 * np.pi * (hour - self.warmest_hour) / 24.0))

    def stiffness_scale(self, temperature_c: np.ndarray) -> np.ndarray:
        """EI(T)/EI_ref (1) at temperatures ``temperature_c`` (°C)."""
        T = np.asarray(temperature_c, float)
        return (1.0 + self.alpha_per_c * (T - self.reference_c)
                + self.freezing_alpha_per_c * np.maximum(0.0, self.freezing_c - T))


@dataclass(frozen=True)
class DamageZone:
    """A loss of EI over ``[from_m, to_m]`` of one span (m from that span's left support).

    The loss grows linearly from 0 at ``start_s`` to ``loss`` at ``end_s`` and stays (a step
    when ``end_s`` equals ``start_s``).

    Attributes:
        span: span index (0 = leftmost).
        x0_m, x1_m: the stretch in deck coordinates (m from the left abutment).
        loss: final fractional loss of EI (0 < loss < 1).
        start_s, end_s: the ramp (s).
    """

    span: int
    x0_m: float
    x1_m: float
    loss: float
    start_s: float
    end_s: float

    @classmethod
    def from_mapping(cls, where: str, data: Any, bridge: Bridge) -> "DamageZone":
        """From ``{span, from_m, to_m, loss, start_s, end_s}``; ``from_m``/``to_m`` default to
        the whole span, ``end_s`` to ``start_s`` (a step)."""
        check_keys(as_mapping(data, where),
                   ("span", "from_m", "to_m", "loss", "start_s", "end_s"), ("span", "loss"), where)
        span = data["span"]
        n = len(bridge.spans)
        if isinstance(span, bool) or not isinstance(span, int) or not 0 <= span < n:
            raise BridgeModalError(f"{where}: span: expected an index 0…{n - 1}, got {span!r}")
        length = bridge.spans[span]
        a = number(f"{where}: from_m", data.get("from_m", 0.0))
        b = number(f"{where}: to_m", data.get("to_m", length))
        if not 0.0 <= a < b <= length:
            raise BridgeModalError(f"{where}: from_m/to_m: need 0 <= from_m < to_m <= {length:g}"
                                   f" (the span), got {a!r}, {b!r}")
        loss = number(f"{where}: loss", data["loss"])
        if not 0.0 < loss < 1.0:
            raise BridgeModalError(f"{where}: loss: must lie in (0, 1), got {data['loss']!r}")
        start = number(f"{where}: start_s", data.get("start_s", 0.0))
        end = number(f"{where}: end_s", data.get("end_s", start))
        if end < start:
            raise BridgeModalError(f"{where}: end_s: must be >= start_s {start:g}, got {end!r}")
        left = bridge.support_positions_m[span]
        return cls(span, left + a, left + b, loss, start, end)

    def loss_at(self, t_s: np.ndarray) -> np.ndarray:
        """Fractional EI loss (1) at times ``t_s`` (s)."""
        t = np.asarray(t_s, float)
        if self.end_s <= self.start_s:
            return np.where(t >= self.start_s, self.loss, 0.0)
        return self.loss * np.clip((t - self.start_s) / (self.end_s - self.start_s), 0.0, 1.0)
