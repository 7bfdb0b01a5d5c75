"""What the exact solver says of a twin run at given moments: the loaded bridge frequencies.

At time t the exact model is the run's bridge with EI scaled by the temperature factor s(t) and,
for a damage stretch that covers a whole span, that span's EI reduced by its loss at t (the
exact solver has one EI per span, so a partial stretch is not represented: the frequencies are
then those of the healthy bridge). The vehicles are the run's, where they are at t. Each bare
mode is followed to its loaded counterpart by shape (``core/tracking.py``).
"""

from __future__ import annotations

import numpy as np

from bridge_modal.core.model import Bridge, Scenario
from bridge_modal.core.tracking import track
from bridge_modal.solver import ModalSolver, solve
from bridge_modal.twin.run import TwinRun

SAMPLES = 121


def bridge_at(run: TwinRun, t_s: float) -> Bridge:
    """The exact model's bridge at time ``t_s`` (s): temperature-scaled EI, whole-span damage."""
    s = float(run.temperature.stiffness_scale(run.temperature.temperature_c(np.array([t_s])))[0])
    ei = [e * s for e in run.bridge.flexural_rigidity]
    for d in run.damage:
        left, right = run.bridge.support_positions_m[d.span:d.span + 2]
        if d.x0_m <= left + 1e-9 and d.x1_m >= right - 1e-9:
            ei[d.span] *= 1.0 - float(d.loss_at(np.array([t_s]))[0])
    return Bridge(run.bridge.spans, tuple(ei), run.bridge.mass_per_length)


def loaded_frequencies(run: TwinRun, t_s: np.ndarray, modes: int) -> np.ndarray:
    """Exact loaded frequency (Hz) of each of the first ``modes`` bare modes at each time
    (s), (len(t), modes); NaN where a mode is not found among the loaded ones."""
    t = np.atleast_1d(np.asarray(t_s, float))
    out = np.full((t.size, modes), np.nan)
    bare0 = solve(Scenario(run.bridge), modes=modes, n_samples=SAMPLES)
    top = bare0.frequencies_hz[-1] * 1.3
    solver = ModalSolver(max_frequency_hz=top * 1.2, n_samples=SAMPLES)
    for i, ti in enumerate(t):
        bridge = bridge_at(run, float(ti))
        bare = solve(Scenario(bridge), modes=modes, n_samples=SAMPLES)
        vehicles = []
        for tv in run.vehicles:
            x = float(tv.wheel1_x_m(ti))
            if x + tv.vehicle.wheelbase >= 0.0 and x <= run.deck_length_m:
                vehicles.append(tv.vehicle.moved_to(x))
        loaded = solver.solve(Scenario(bridge, tuple(vehicles)))
        out[i] = track(bridge, bare.modes, loaded.modes).frequencies_hz
    return out
