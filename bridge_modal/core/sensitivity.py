"""How each natural frequency responds to a change of each span's flexural rigidity.

For a self-adjoint eigenproblem the derivative of an eigenvalue with respect to a stiffness
parameter is the mode's strain energy in that part over its kinetic energy norm; for the
continuous beam, ``∂ω²/∂EI_s = ∫_s φ''² dx / ∫ m φ² dx``. In relative terms,

    S_ks = ∂ ln f_k / ∂ ln EI_s = ½ · (strain energy of mode k in span s) / (its total),

so each row sums to ½ (scaling every EI by (1 + ε) scales every frequency by √(1 + ε)) and a
single span has S = ½. We take S from the exact solver itself by central differences of
ln f in ln EI (step ``1e-4``: the truncation error is ~h² ≈ 1e-8 and the exact roots are
converged far below it), which needs no shape derivatives and holds with vehicles on the
deck, where the energy identity also counts the vehicles. The FE solver is the independent
check (``test/test_locator.py``).

Everything here is dimensionless: a relative change of EI maps to a relative change of f.
"""

from __future__ import annotations

import math

import numpy as np

from bridge_modal.core.exact import solve_exact
from bridge_modal.core.model import Bridge, Scenario
from bridge_modal.errors import BridgeModalError

#: Relative step of EI for the central differences.
STEP = 1e-4


def ei_sensitivities(scenario: Scenario, modes: int, *, step: float = STEP) -> np.ndarray:
    """``S[k, s] = ∂ ln f_k / ∂ ln EI_s`` (1) for the lowest ``modes`` modes of ``scenario``
    (bridge and vehicles) and each span s, by central differences of the exact solver.

    Raises BridgeModalError when the modes cannot be followed through the step (a repeated
    root, whose derivative is not defined per mode)."""
    if not (isinstance(modes, int) and modes >= 1):
        raise BridgeModalError(f"sensitivities: modes must be a positive integer, got {modes!r}")
    if not 0 < step < 0.01:
        raise BridgeModalError(f"sensitivities: step must be in (0, 0.01), got {step!r}")
    b = scenario.bridge
    base = solve_exact(scenario, modes=modes).frequencies_hz
    if len(base) < modes:
        raise BridgeModalError(f"sensitivities: the bridge has {len(base)} modes in range, "
                               f"{modes} asked")
    gaps = np.diff(np.asarray(base))
    if gaps.size and np.min(gaps / np.asarray(base[:-1])) < 10 * step:
        raise BridgeModalError("sensitivities: two modes are closer than the step (a repeated "
                               "root): the derivative is not defined per mode")
    out = np.zeros((modes, len(b.spans)))
    ei = np.asarray(b.flexural_rigidity, float)
    for s in range(len(b.spans)):
        f = []
        for sign in (+1, -1):
            e = ei.copy()
            e[s] *= 1 + sign * step
            moved = Scenario(Bridge(b.spans, tuple(e), b.mass_per_length), scenario.vehicles)
            f.append(np.asarray(solve_exact(moved, modes=modes).frequencies_hz[:modes]))
        out[:, s] = (np.log(f[0]) - np.log(f[1])) / (math.log1p(step) - math.log1p(-step))
    return out


class SpanResponse:
    """The exact log shifts ``g(θ) = ln f_k(EI_s·e^θ_s) − ln f_k(EI)`` of the lowest ``modes``
    modes of ``scenario`` when each span's EI is scaled by ``e^θ_s``, and their Jacobian
    ``∂g/∂θ`` (:func:`ei_sensitivities` of the changed bridge) — the locator's model beyond
    first order. Modes are taken in frequency order (a loss large enough to reorder two modes
    is beyond what the locator is for).

    Solves are made on a lattice of θ (``lattice``, 0.002 ≈ 0.2 % of EI) and kept (the
    ``cache`` most recent); between lattice points the shift is the nearest point's plus its
    Jacobian times the offset, whose error (½·θ-offset²·curvature, ≲ 1e-6) is far below
    any frequency's scatter. So a locator re-estimating each window near the same θ solves
    nothing new."""

    def __init__(self, scenario: Scenario, modes: int, *, lattice: float = 0.002,
                 cache: int = 256):
        if not 0 < lattice < 0.05:
            raise BridgeModalError(f"span response: lattice must be in (0, 0.05), got "
                                   f"{lattice!r}")
        self.scenario, self.modes = scenario, modes
        self.lattice = float(lattice)
        self._max = int(cache)
        self._cache: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        self.solves = 0
        f0 = solve_exact(scenario, modes=modes).frequencies_hz
        if len(f0) < modes:
            raise BridgeModalError(f"span response: the bridge has {len(f0)} modes in range, "
                                   f"{modes} asked")
        self._ln_f0 = np.log(np.asarray(f0[:modes], float))
        self.spans = len(scenario.bridge.spans)

    def _at(self, key: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        hit = self._cache.pop(key, None)
        if hit is None:
            b = self.scenario.bridge
            ei = np.broadcast_to(np.asarray(b.flexural_rigidity, float), (self.spans,)) * \
                np.exp(np.asarray(key, float) * self.lattice)
            moved = Scenario(Bridge(b.spans, tuple(float(x) for x in ei), b.mass_per_length),
                             self.scenario.vehicles)
            f = solve_exact(moved, modes=self.modes).frequencies_hz
            if len(f) < self.modes:
                raise BridgeModalError(f"span response: {len(f)} modes in range at θ "
                                       f"{np.asarray(key) * self.lattice}")
            hit = (np.log(np.asarray(f[:self.modes], float)) - self._ln_f0,
                   ei_sensitivities(moved, self.modes))
            self.solves += 1
            if len(self._cache) >= self._max:
                self._cache.pop(next(iter(self._cache)))
        self._cache[key] = hit            # most recent last
        return hit

    def __call__(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(g, J)`` at ``theta`` (ln EI change per span): the log shift per mode, (modes,),
        and its Jacobian, (modes, spans). Raises BridgeModalError where the modes cannot be
        followed (a repeated root)."""
        th = np.asarray(theta, float)
        if th.shape != (self.spans,) or not np.all(np.isfinite(th)):
            raise BridgeModalError(f"span response: theta must be {self.spans} finite values, "
                                   f"got {th!r}")
        key = tuple(int(k) for k in np.rint(th / self.lattice))
        g, J = self._at(key)
        return g + J @ (th - np.asarray(key, float) * self.lattice), J
