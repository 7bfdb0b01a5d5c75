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

**Shapes at the sensors.** Frequencies alone cannot tell apart spans that every mode strains
alike (the outer spans of a symmetric bridge). A loss in one of them tilts the mode shapes
towards it, and the sensors see the tilt: 1–3 % of a shape's peak for a 2 % loss of an outer
span of the three-span bridge, against a per-window scatter of identified shapes of about as
much — which averages down over windows. :class:`ShapeBasis` turns a shape at the sensors into
coordinates free of its scale and sign: ``r_k = B_kᵀ φ_k / (u_kᵀ φ_k)``, with ``u_k`` the
healthy model's shape at the sensors (unit norm) and ``B_k`` an orthonormal basis of the
directions across it (c − 1 per mode for c sensors), so the healthy model sits at r = 0 and
``∂r/∂ln EI`` comes from the exact solver by the same central differences.
"""

from __future__ import annotations

import math

import numpy as np

from dataclasses import dataclass
from typing import Sequence

from bridge_modal.core.exact import solve_exact
from bridge_modal.core.model import Bridge, Scenario
from bridge_modal.core.results import deflections_at
from bridge_modal.errors import BridgeModalError

#: Relative step of EI for the central differences.
STEP = 1e-4
#: Deck samples of the exact shapes read at the sensors (linear interpolation between them
#: errs by < 0.1 % of a mode's peak for the lowest ~10 modes, smoothly in EI, so that the
#: central differences see almost none of it).
SHAPE_SAMPLES = 801
#: A shape whose projection on the reference is below this share of its norm is not that
#: mode (MAC < 0.25): its coordinates are not formed.
MIN_PROJECTION = 0.5


@dataclass(frozen=True)
class ShapeBasis:
    """Scale- and sign-free coordinates of mode shapes at fixed sensors (see the module doc).

    Attributes:
        positions_m: the sensors (m from the left abutment), (c,).
        unit: the reference shapes at the sensors, unit norm, (c, modes).
        across: per mode an orthonormal basis of the directions across its reference shape,
            (modes, c, c − 1).
    """

    positions_m: tuple[float, ...]
    unit: np.ndarray
    across: np.ndarray

    @classmethod
    def of(cls, reference: np.ndarray, positions_m: Sequence[float]) -> "ShapeBasis":
        """From the reference shapes ``reference`` (c, modes) at ``positions_m`` (m); c ≥ 2.
        Raises BridgeModalError for fewer sensors or a reference that vanishes there."""
        ref = np.asarray(reference, float)
        c = len(positions_m)
        if c < 2 or ref.ndim != 2 or ref.shape[0] != c or not np.all(np.isfinite(ref)):
            raise BridgeModalError(f"shapes: reference must be finite ({c} sensors ≥ 2, "
                                   f"modes), got shape {ref.shape}")
        norm = np.linalg.norm(ref, axis=0)
        if np.any(norm == 0):
            raise BridgeModalError(f"shapes: mode {int(np.argmin(norm)) + 1} does not move at "
                                   f"the sensors {list(positions_m)} m")
        unit = ref / norm
        # The complement of u: the left singular vectors of I − uuᵀ with singular value 1.
        across = np.stack([np.linalg.svd(np.eye(c) - np.outer(u, u))[0][:, :c - 1]
                           for u in unit.T])
        return cls(tuple(float(x) for x in positions_m), unit, across)

    @property
    def rows(self) -> int:
        """Coordinates per set of shapes: modes × (c − 1)."""
        return self.across.shape[0] * self.across.shape[2]

    def coordinates(self, shapes: np.ndarray) -> np.ndarray:
        """The coordinates of ``shapes`` (c, modes; a column of NaN: that mode not seen),
        (modes × (c − 1),), mode by mode; NaN for a mode not seen or not this one (its
        projection on the reference below :data:`MIN_PROJECTION` of its norm)."""
        S = np.asarray(shapes, float)
        c, m = self.unit.shape
        if S.shape != (c, m):
            raise BridgeModalError(f"shapes: expected ({c}, {m}) values at the sensors, got "
                                   f"{S.shape}")
        out = np.full((m, c - 1), np.nan)
        for k in range(m):
            phi = S[:, k]
            if not np.all(np.isfinite(phi)):
                continue
            p = float(self.unit[:, k] @ phi)
            if abs(p) < MIN_PROJECTION * np.linalg.norm(phi):
                continue
            out[k] = self.across[k].T @ phi / p
        return out.reshape(-1)


def observe(scenario: Scenario, modes: int, shapes: ShapeBasis | None = None) -> np.ndarray:
    """What the locator compares: ``ln f`` of the lowest ``modes`` modes (ln Hz), followed,
    with ``shapes``, by the coordinates of their shapes at its sensors (1). Raises
    BridgeModalError when fewer modes are in range."""
    r = solve_exact(scenario, modes=modes,
                    n_samples=SHAPE_SAMPLES if shapes is not None else 201)
    if len(r.modes) < modes:
        raise BridgeModalError(f"sensitivities: the bridge has {len(r.modes)} modes in range, "
                               f"{modes} asked")
    ln_f = np.log(np.asarray(r.frequencies_hz[:modes], float))
    if shapes is None:
        return ln_f
    return np.concatenate([ln_f, shapes.coordinates(deflections_at(r.modes[:modes],
                                                                   shapes.positions_m))])


def ei_sensitivities(scenario: Scenario, modes: int, *, step: float = STEP) -> np.ndarray:
    """``S[k, s] = ∂ ln f_k / ∂ ln EI_s`` (1) for the lowest ``modes`` modes of ``scenario``
    (bridge and vehicles) and each span s, by central differences of the exact solver.

    Raises BridgeModalError when the modes cannot be followed through the step (a repeated
    root, whose derivative is not defined per mode)."""
    if not (isinstance(modes, int) and modes >= 1):
        raise BridgeModalError(f"sensitivities: modes must be a positive integer, got {modes!r}")
    if not 0 < step < 0.01:
        raise BridgeModalError(f"sensitivities: step must be in (0, 0.01), got {step!r}")
    return observation_jacobian(scenario, modes, None, step=step)


def observation_jacobian(scenario: Scenario, modes: int, shapes: ShapeBasis | None, *,
                         step: float = STEP) -> np.ndarray:
    """``∂ observe / ∂ ln EI_s`` (1) per observation row and span, by central differences of
    the exact solver: (modes [+ shape rows], spans). Raises BridgeModalError when the modes
    cannot be followed through the step (a repeated root)."""
    b = scenario.bridge
    base = np.exp(observe(scenario, modes)[:modes])
    gaps = np.diff(base)
    if gaps.size and np.min(gaps / base[:-1]) < 10 * step:
        raise BridgeModalError("sensitivities: two modes are closer than the step (a repeated "
                               "root): the derivative is not defined per mode")
    out = np.zeros((modes + (shapes.rows if shapes is not None else 0), len(b.spans)))
    ei = np.asarray(b.flexural_rigidity, float)
    for s in range(len(b.spans)):
        o = []
        for sign in (+1, -1):
            e = ei.copy()
            e[s] *= 1 + sign * step
            moved = Scenario(Bridge(b.spans, tuple(e), b.mass_per_length), scenario.vehicles)
            o.append(observe(moved, modes, shapes))
        out[:, s] = (o[0] - o[1]) / (math.log1p(step) - math.log1p(-step))
    return out


class SpanResponse:
    """The exact shifts ``g(θ) = observe(EI_s·e^θ_s) − observe(EI)`` of the lowest ``modes``
    modes of ``scenario`` (log frequencies, then — with ``shapes`` — their shape coordinates)
    when each span's EI is scaled by ``e^θ_s``, and their Jacobian ``∂g/∂θ``
    (:func:`observation_jacobian` of the changed bridge) — the locator's model beyond first
    order. Modes are taken in frequency order (a loss large enough to reorder two modes is
    beyond what the locator is for).

    Solves are made on a lattice of θ (``lattice``, 0.002 ≈ 0.2 % of EI) and kept (the
    ``cache`` most recent); between lattice points the shift is the nearest point's plus its
    Jacobian times the offset, whose error (½·θ-offset²·curvature, ≲ 1e-6) is far below
    any frequency's scatter. So a locator re-estimating each window near the same θ solves
    nothing new."""

    def __init__(self, scenario: Scenario, modes: int, *, lattice: float = 0.002,
                 cache: int = 256, shapes: ShapeBasis | None = None):
        if not 0 < lattice < 0.05:
            raise BridgeModalError(f"span response: lattice must be in (0, 0.05), got "
                                   f"{lattice!r}")
        self.scenario, self.modes, self.shapes = scenario, modes, shapes
        self.lattice = float(lattice)
        self._max = int(cache)
        self._cache: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        self.solves = 0
        try:
            self._o0 = observe(scenario, modes, shapes)
        except BridgeModalError as exc:
            raise BridgeModalError(f"span response: {exc}") from None
        self.spans = len(scenario.bridge.spans)

    def _at(self, key: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        hit = self._cache.pop(key, None)
        if hit is None:
            b = self.scenario.bridge
            ei = np.broadcast_to(np.asarray(b.flexural_rigidity, float), (self.spans,)) * \
                np.exp(np.asarray(key, float) * self.lattice)
            moved = Scenario(Bridge(b.spans, tuple(float(x) for x in ei), b.mass_per_length),
                             self.scenario.vehicles)
            try:
                o = observe(moved, self.modes, self.shapes)
            except BridgeModalError as exc:
                raise BridgeModalError(f"span response at θ {np.asarray(key) * self.lattice}: "
                                       f"{exc}") from None
            hit = (o - self._o0, observation_jacobian(moved, self.modes, self.shapes))
            self.solves += 1
            if len(self._cache) >= self._max:
                self._cache.pop(next(iter(self._cache)))
        self._cache[key] = hit            # most recent last
        return hit

    def at_rest(self) -> tuple[np.ndarray, np.ndarray]:
        """``(g, J)`` at no change (θ = 0): zeros and the exact sensitivities of every row,
        (rows, spans) — :func:`observation_jacobian`, solved once and kept."""
        return self(np.zeros(self.spans))

    def __call__(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(g, J)`` at ``theta`` (ln EI change per span): the shift per observation row,
        (rows,), and its Jacobian, (rows, spans). Raises BridgeModalError where the modes
        cannot be followed (a repeated root)."""
        th = np.asarray(theta, float)
        if th.shape != (self.spans,) or not np.all(np.isfinite(th)):
            raise BridgeModalError(f"span response: theta must be {self.spans} finite values, "
                                   f"got {th!r}")
        key = tuple(int(k) for k in np.rint(th / self.lattice))
        g, J = self._at(key)
        return g + J @ (th - np.asarray(key, float) * self.lattice), J
