"""What a modal solve returns, the same for the exact and the FE solver."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

#: A mode is bridge-dominated, and seen by deck sensors, when at least this share of its
#: kinetic energy is in the bridge.
BRIDGE_DOMINATED_FRACTION = 0.5


@dataclass(frozen=True)
class VehicleAmplitude:
    """A vehicle's part of a mode shape (same scale as the mode's deck deflection).

    Attributes:
        id: vehicle id.
        wheel_1_m, wheel_2_m: wheel displacements Y_t1, Y_t2 (m per unit mode).
        body_m: body bounce Y_b at the centre of gravity.
        pitch_rad: body pitch θ (positive when the wheel-2 end rises).
    """

    id: str
    wheel_1_m: float
    wheel_2_m: float
    body_m: float
    pitch_rad: float


@dataclass(frozen=True)
class Mode:
    """One natural mode of the loaded bridge.

    Attributes:
        omega_rad_s: circular natural frequency ω in rad/s.
        frequency_hz: ω / 2π in Hz.
        bridge_energy_fraction: ∫ m φ² dx over the deck divided by that plus
            Σ (m_t1 Y_t1² + m_t2 Y_t2² + m_b Y_b² + I_b θ²) over the vehicles (kinetic energy
            share of the bridge, 0…1).
        kind: "bridge" when the fraction is ≥ 0.5, else "vehicle".
        x_m: positions along the deck (m) at which ``deflection`` is sampled.
        deflection: deck deflection at ``x_m``; the mode is scaled so that the largest
            translation in it (deck or vehicle) is +1.
        vehicle_ids: ids of the vehicles in the model, in the order of ``vehicle_dofs``.
        vehicle_dofs: shape (vehicles, 4): Y_t1, Y_t2, Y_b (m) and θ (rad) of each vehicle,
            same scale as ``deflection``; ``vehicles`` gives them as named records.
        multiplicity: how many modes share this frequency (a repeated root is listed that many
            times, each entry with its own shape).
    """

    omega_rad_s: float
    frequency_hz: float
    bridge_energy_fraction: float
    kind: str
    x_m: np.ndarray = field(repr=False)
    deflection: np.ndarray = field(repr=False)
    vehicle_ids: tuple[str, ...] = field(repr=False, default=())
    vehicle_dofs: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 4)))
    multiplicity: int = 1

    @property
    def vehicles(self) -> tuple[VehicleAmplitude, ...]:
        """The vehicles' part of the mode as named records (built on access)."""
        return tuple(VehicleAmplitude(vid, *(float(a) for a in row))
                     for vid, row in zip(self.vehicle_ids, self.vehicle_dofs))

    def to_dict(self, shapes: bool = False) -> dict:
        """A JSON-ready dict (frequencies and fraction; shapes only if ``shapes``)."""
        out = {
            "omega_rad_s": self.omega_rad_s,
            "frequency_hz": self.frequency_hz,
            "bridge_energy_fraction": self.bridge_energy_fraction,
            "kind": self.kind,
        }
        if self.multiplicity > 1:
            out["multiplicity"] = self.multiplicity
        if shapes:
            out["x_m"] = self.x_m.tolist()
            out["deflection"] = self.deflection.tolist()
            out["vehicles"] = [vars(v).copy() for v in self.vehicles]
        return out


def deflections_at(modes: Sequence[Mode], x_m: Sequence[float]) -> np.ndarray:
    """The deck deflection of each mode at positions ``x_m`` (m from the left abutment),
    linearly interpolated between its samples: (positions, modes)."""
    x = np.asarray(x_m, float)
    return np.array([np.interp(x, m.x_m, m.deflection) for m in modes]).reshape(
        len(modes), x.size).T


@dataclass(frozen=True)
class ModalResult:
    """Natural frequencies and modes of a loaded bridge, ascending.

    Attributes:
        modes: every natural mode found, ascending by frequency, repeated roots repeated.
        method: "exact" or "fe".
        count_verified: True when an independent eigenvalue count proves the list complete:
            the number of natural frequencies below ``count_limit_rad_s`` equals the number of
            modes returned up to it and every returned root was isolated by the count.
        count_limit_rad_s: where that count was taken (rad/s); NaN if none.
        count_at_limit: the count there (−1 if none).
        vehicles_on_deck: ids of the vehicles in the model.
        vehicles_left_out: ``{id: reason}`` of vehicles not in the model.
        wheels_on_ground: "id:wheel" of wheels resting on rigid ground (off the deck or over a
            support).
        problems: numerical trouble met on the way (empty when all went well).
        evaluations: how many trial frequencies the solver evaluated (a cost figure).
        warm_started: whether the previous result's roots were reused.
    """

    modes: tuple[Mode, ...]
    method: str
    count_verified: bool
    count_limit_rad_s: float
    count_at_limit: int
    vehicles_on_deck: tuple[str, ...]
    vehicles_left_out: dict
    wheels_on_ground: tuple[str, ...] = ()
    problems: tuple[str, ...] = ()
    evaluations: int = 0
    warm_started: bool = False

    @property
    def omegas_rad_s(self) -> np.ndarray:
        """All natural frequencies in rad/s."""
        return np.array([m.omega_rad_s for m in self.modes])

    @property
    def frequencies_hz(self) -> np.ndarray:
        """All natural frequencies in Hz."""
        return np.array([m.frequency_hz for m in self.modes])

    @property
    def bridge_modes(self) -> tuple[Mode, ...]:
        """The bridge-dominated modes (what a deck sensor sees)."""
        return tuple(m for m in self.modes if m.kind == "bridge")

    @property
    def bridge_frequencies_hz(self) -> np.ndarray:
        """Frequencies (Hz) of the bridge-dominated modes, ascending."""
        return np.array([m.frequency_hz for m in self.bridge_modes])

    def to_dict(self, shapes: bool = False) -> dict:
        """The JSON form printed by ``bridge-modal solve --json``."""
        limit = self.count_limit_rad_s
        return {
            "method": self.method,
            "modes": [m.to_dict(shapes) for m in self.modes],
            "bridge_frequencies_hz": self.bridge_frequencies_hz.tolist(),
            "count_verified": self.count_verified,
            "count_limit_rad_s": None if math.isnan(limit) else limit,
            "count_at_limit": self.count_at_limit,
            "vehicles_on_deck": list(self.vehicles_on_deck),
            "vehicles_left_out": dict(self.vehicles_left_out),
            "wheels_on_ground": list(self.wheels_on_ground),
            "problems": list(self.problems),
        }
