"""The half-car's stiffness and mass (paper Eqs. 4–5, with the Eq. 26 slip corrected) and its
frequencies on rigid ground (Table 4).

Degrees of freedom, in this order: ``(w1, w2, Y_t1, Y_t2, Y_b, θ)`` — the deck deflections under
wheel 1 and wheel 2 (m), the wheel displacements (m), the body's bounce at its centre of gravity
(m) and its pitch (rad, positive when the wheel-2 end rises). The springs stretch by

* tyre i:        ``Y_ti − w_i``
* suspension 1:  ``Y_b − s1·a·θ − Y_t1``
* suspension 2:  ``Y_b + s2·a·θ − Y_t2``

so the stiffness is ``Σ k Bᵀ B`` over the four springs; it is symmetric, as ERRATA.md notes a
consistent relative displacement must give. The mass matrix is ``diag(0, 0, m_t1, m_t2, m_b, I_b)``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.linalg

from bridge_modal.core.model import VEHICLE_PARAMETER_KEYS, Vehicle


@lru_cache(maxsize=4096)
def _matrices(params: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    p = dict(zip(VEHICLE_PARAMETER_KEYS, params))
    s1a = p["cg_fraction"] * p["wheelbase"]
    s2a = (1.0 - p["cg_fraction"]) * p["wheelbase"]
    springs = (
        (p["tyre_stiffness_1"], np.array([-1.0, 0.0, 1.0, 0.0, 0.0, 0.0])),
        (p["tyre_stiffness_2"], np.array([0.0, -1.0, 0.0, 1.0, 0.0, 0.0])),
        (p["suspension_stiffness_1"], np.array([0.0, 0.0, -1.0, 0.0, 1.0, -s1a])),
        (p["suspension_stiffness_2"], np.array([0.0, 0.0, 0.0, -1.0, 1.0, s2a])),
    )
    K = np.zeros((6, 6))
    for k, b in springs:
        K += k * np.outer(b, b)
    M = np.diag([0.0, 0.0, p["wheel_mass_1"], p["wheel_mass_2"], p["body_mass"],
                 p["body_pitch_inertia"]])
    K.setflags(write=False)
    M.setflags(write=False)
    return K, M


def _key(v: Vehicle) -> tuple[float, ...]:
    return v.parameter_key


def vehicle_matrices(v: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Static stiffness (N/m, N, N·m) and mass (kg, kg·m²) of one half-car, 6×6, DOFs
    ``(w1, w2, Y_t1, Y_t2, Y_b, θ)`` (read-only arrays, cached per parameter set: traffic
    repeats the same vehicle classes)."""
    return _matrices(_key(v))


@lru_cache(maxsize=4096)
def _rigid_ground_modes(params: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    K, M = _matrices(params)
    lam2, phi = scipy.linalg.eigh(K[2:, 2:], M[2:, 2:])
    lam2.setflags(write=False)
    phi.setflags(write=False)
    return lam2, phi


def rigid_ground_modes(v: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """ω² (rad²/s², ascending) and mass-normalised shapes (columns, DOFs Y_t1, Y_t2, Y_b, θ)
    of the vehicle with both tyres on rigid ground."""
    return _rigid_ground_modes(_key(v))


def rigid_ground_frequencies(v: Vehicle) -> np.ndarray:
    """The vehicle's four natural frequencies with both tyres on rigid ground, in rad/s,
    ascending (the paper's Table 4; also the poles a condensed vehicle adds to the count)."""
    return np.sqrt(np.clip(rigid_ground_modes(v)[0], 0.0, None))

