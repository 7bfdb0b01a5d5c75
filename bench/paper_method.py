"""The paper's method as written, the benchmark baseline: numerical assembly of the coefficient
matrix H(ω) (Sects. 3–4, Eqs. 8–56) and the half-interval method on the sign of det H.

Unknowns are the paper's: four coefficients A, B, C, D of Eq. (3) per section, in the section's
local coordinate ξ, and four amplitudes (Y_t1, Y_t2, Y_b, θ) per vehicle. Equations: pinned ends
(Eqs. 45–53), continuity and the shear jump at each wheel (Eqs. 7–23), the support conditions
(Eqs. 33–42) and the vehicle equations (Eqs. 25–32, with the Eq. 26 slip corrected). H is dense
and not symmetric. Roots are located by scanning a frequency grid for sign changes of det H
(log-determinant, so it does not overflow) and bisecting each change ("half-interval method").

This is deliberately the paper's algorithm, not ours: it is here to be measured against.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge_modal.core.layout import build_layout  # noqa: E402
from bridge_modal.core.model import Scenario  # noqa: E402
from bridge_modal.core.vehicle import vehicle_matrices  # noqa: E402


class PaperH:
    """H(ω) of one layout (same sections as the exact solver: cut at supports and wheels)."""

    def __init__(self, scenario: Scenario):
        # The paper has no merging rule; positions are kept as given (1e-9 of the deck).
        lay = build_layout(scenario, merge_tolerance_m=1e-9 * scenario.bridge.length_m)
        self.layout = lay
        self.ns = lay.section_length_m.size
        self.nv = len(lay.vehicles)
        self.n = 4 * self.ns + 4 * self.nv
        self.KM = [vehicle_matrices(v) for v in lay.vehicles]
        # wheels at each node: list of (vehicle index, wheel 0/1)
        self.at_node: dict[int, list[tuple[int, int]]] = {}
        for iv, nodes in enumerate(lay.wheel_node):
            for k in (0, 1):
                if nodes[k] >= 0:
                    self.at_node.setdefault(int(nodes[k]), []).append((iv, k))

    def matrix(self, omega: float) -> np.ndarray:
        lay = self.layout
        H = np.zeros((self.n, self.n))
        beta = math.sqrt(omega) * (lay.section_mass_per_length / lay.section_flexural_rigidity) ** 0.25
        EI = lay.section_flexural_rigidity
        row = 0

        def end_rows(s: int, at_end: bool) -> np.ndarray:
            """φ, φ'/β, φ''/β², φ'''/β³ of section s at ξ = 0 or ξ = l, as rows over A…D."""
            if not at_end:
                return np.array([[0, 1, 0, 1], [1, 0, 1, 0], [0, -1, 0, 1], [-1, 0, 1, 0]], float)
            bl = beta[s] * lay.section_length_m[s]
            sn, cs, sh, ch = math.sin(bl), math.cos(bl), math.sinh(bl), math.cosh(bl)
            return np.array([[sn, cs, sh, ch], [cs, -sn, ch, sh], [-sn, -cs, sh, ch],
                             [-cs, sn, ch, sh]])

        def col(s: int) -> slice:
            return slice(4 * s, 4 * s + 4)

        def vcol(iv: int) -> int:
            return 4 * self.ns + 4 * iv

        # Left abutment: φ = 0, φ'' = 0 (Eq. 46).
        r0 = end_rows(0, False)
        H[row, col(0)] = r0[0]; row += 1
        H[row, col(0)] = r0[2]; row += 1
        for node in range(1, lay.n_nodes - 1):
            sl, sr = node - 1, node
            L_ = end_rows(sl, True)
            R_ = end_rows(sr, False)
            b_l, b_r = beta[sl], beta[sr]
            if lay.node_is_support[node]:
                # Eqs. (37)–(40).
                H[row, col(sl)] = L_[0]; row += 1
                H[row, col(sr)] = R_[0]; row += 1
                H[row, col(sl)] = b_l * L_[1]; H[row, col(sr)] = -b_r * R_[1]; row += 1
                H[row, col(sl)] = EI[sl] * b_l ** 2 * L_[2]
                H[row, col(sr)] = -EI[sr] * b_r ** 2 * R_[2]; row += 1
            else:
                # Eqs. (8)–(11): continuity of φ, φ', φ'' and the shear jump.
                H[row, col(sl)] = L_[0]; H[row, col(sr)] = -R_[0]; row += 1
                H[row, col(sl)] = b_l * L_[1]; H[row, col(sr)] = -b_r * R_[1]; row += 1
                H[row, col(sl)] = EI[sl] * b_l ** 2 * L_[2]
                H[row, col(sr)] = -EI[sr] * b_r ** 2 * R_[2]; row += 1
                H[row, col(sl)] = -EI[sl] * b_l ** 3 * L_[3]
                H[row, col(sr)] = EI[sr] * b_r ** 3 * R_[3]
                for iv, k in self.at_node.get(node, ()):
                    ka = self.KM[iv][0][k, k]
                    # tyre force k_a (Y_t − φ) acts upward on the beam
                    H[row, col(sl)] += ka * L_[0]
                    H[row, vcol(iv) + k] -= ka
                row += 1
        # Right abutment: φ(l) = 0, φ''(l) = 0 (Eq. 51).
        rl = end_rows(self.ns - 1, True)
        H[row, col(self.ns - 1)] = rl[0]; row += 1
        H[row, col(self.ns - 1)] = rl[2]; row += 1
        # Vehicle equations (Eqs. 25–28): (K_vv − ω² M_vv) Y + K_vc φ(wheel) = 0.
        for iv in range(self.nv):
            K, M = self.KM[iv]
            A = K[2:, 2:] - omega ** 2 * M[2:, 2:]
            c0 = vcol(iv)
            H[row:row + 4, c0:c0 + 4] = A
            for k in (0, 1):
                node = lay.wheel_node[iv, k]
                if node >= 0 and not lay.node_is_support[node]:
                    # φ at the wheel, from the section to its left (ξ = l).
                    H[row:row + 4, col(node - 1)] += np.outer(K[2:, k], end_rows(node - 1, True)[0])
            row += 4
        assert row == self.n
        return H

    def sign_logdet(self, omega: float) -> tuple[float, float]:
        return np.linalg.slogdet(self.matrix(omega))


def half_interval_roots(scenario: Scenario, omega_max: float, step: float,
                        rel_tol: float = 1e-12) -> tuple[np.ndarray, int]:
    """Scan (step rad/s) for sign changes of det H up to omega_max, bisect each to rel_tol.

    Returns (roots in rad/s, number of det H evaluations)."""
    H = PaperH(scenario)
    grid = np.arange(step, omega_max + step, step)
    signs = np.array([H.sign_logdet(w)[0] for w in grid])
    evals = grid.size
    roots = []
    for i in np.flatnonzero(signs[:-1] * signs[1:] < 0):
        lo, hi, s_lo = grid[i], grid[i + 1], signs[i]
        while hi - lo > rel_tol * hi:
            mid = 0.5 * (lo + hi)
            s = H.sign_logdet(mid)[0]
            evals += 1
            if s == s_lo:
                lo = mid
            else:
                hi = mid
        roots.append(0.5 * (lo + hi))
    return np.array(roots), evals
