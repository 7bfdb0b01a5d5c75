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

import numpy as np
import scipy.linalg

from bridge_modal.core.model import Vehicle


def vehicle_matrices(v: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Static stiffness (N/m, N, N·m) and mass (kg, kg·m²) of one half-car, 6×6, DOFs
    ``(w1, w2, Y_t1, Y_t2, Y_b, θ)``."""
    s1a = v.cg_fraction * v.wheelbase
    s2a = (1.0 - v.cg_fraction) * v.wheelbase
    springs = (
        (v.tyre_stiffness_1, np.array([-1.0, 0.0, 1.0, 0.0, 0.0, 0.0])),
        (v.tyre_stiffness_2, np.array([0.0, -1.0, 0.0, 1.0, 0.0, 0.0])),
        (v.suspension_stiffness_1, np.array([0.0, 0.0, -1.0, 0.0, 1.0, -s1a])),
        (v.suspension_stiffness_2, np.array([0.0, 0.0, 0.0, -1.0, 1.0, s2a])),
    )
    K = sum(k * np.outer(b, b) for k, b in springs)
    M = np.diag([0.0, 0.0, v.wheel_mass_1, v.wheel_mass_2, v.body_mass, v.body_pitch_inertia])
    return K, M


def rigid_ground_frequencies(v: Vehicle) -> np.ndarray:
    """The vehicle's four natural frequencies with both tyres on rigid ground, in rad/s,
    ascending (the paper's Table 4; also the poles a condensed vehicle would add)."""
    K, M = vehicle_matrices(v)
    eig = scipy.linalg.eigh(K[2:, 2:], M[2:, 2:], eigvals_only=True)
    return np.sqrt(np.clip(eig, 0.0, None))

