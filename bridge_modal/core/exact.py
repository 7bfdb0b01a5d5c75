"""The exact solver: natural frequencies and modes of a continuous bridge carrying half-cars.

Formulation (argued). The paper assembles the boundary and continuity conditions of every
section into one non-symmetric matrix H(ω) of the coefficients A…D (Eqs. 12–56) and scans
``det H`` for sign changes. We solve the same boundary-value problem, equally exactly, in
dynamic-stiffness form: each section is condensed onto its end deflections and slopes
(``section.py``), each vehicle onto the deck deflections under its wheels (``counting.py``).
Three things follow that the paper's form cannot give:

* the matrix is symmetric, so its inertia exists and the Wittrick–Williams count proves that no
  root is missed — close pairs and repeated roots included (``spectrum.py``);
* the unknowns are local to each section and the hyperbolic functions are scaled, so nothing
  overflows however long the bridge or high the mode;
* it is block tridiagonal along the deck, so one evaluation costs O(log sections) vectorised
  steps for a whole batch of trial frequencies.

Mode shapes come from the null vector of the uncondensed system (``mode_shapes.py``).
Warm start: passing the previous result's frequencies brackets each new root between the gaps of
the old ones; the count at those gaps re-proves completeness, so a layout that changed a lot
costs more but is never wrong.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from bridge_modal.core.counting import CountingSystem
from bridge_modal.core.layout import Layout, build_layout
from bridge_modal.core.mode_shapes import exact_modes
from bridge_modal.core.model import Scenario
from bridge_modal.core.results import ModalResult
from bridge_modal.core.spectrum import find_roots


def lowest_frequency_scale(layout: Layout, vehicle_frequencies: ArrayLike) -> float:
    """A rough size (rad/s) of the lowest natural frequency: the lowest simply supported span
    frequency or the lowest of the vehicles' rigid-ground frequencies, whichever is lower."""
    b = layout.bridge
    spans = [(math.pi / L) ** 2 * math.sqrt(ei / m)
             for L, ei, m in zip(b.spans, b.flexural_rigidity, b.mass_per_length)]
    return min(spans + [float(f) for f in np.ravel(vehicle_frequencies)])


def solve_exact(scenario: Scenario, *, modes: int | None = None,
                max_frequency_hz: float | None = None,
                warm_start: ArrayLike | None = None,
                n_samples: int = 201,
                windows_hz: Sequence[tuple[float, float]] | None = None) -> ModalResult:
    """Every natural frequency of the loaded bridge from 0 up to ``modes`` roots or
    ``max_frequency_hz``, ascending, with a completeness proof.

    Args:
        scenario: bridge and vehicles (validated).
        modes: number of lowest modes wanted.
        max_frequency_hz: or every mode below this frequency (Hz).
        warm_start: previous roots in rad/s (e.g. ``previous.omegas_rad_s``) to start from.
        n_samples: deck points at which mode shapes are sampled.
        windows_hz: or every mode inside these disjoint frequency intervals (Hz); the count
            then proves each window complete (``count_at_limit`` is their total).
    """
    layout = build_layout(scenario)
    cs = CountingSystem(layout)
    omega_max = None if max_frequency_hz is None else 2.0 * math.pi * max_frequency_hz
    guesses = None
    if warm_start is not None and np.size(warm_start):
        guesses = np.asarray(warm_start, dtype=float)
    # The vehicles' rigid-ground frequencies: the search scale and the poles that bracketing
    # points keep clear of.
    poles = cs.vehicle_poles_rad_s
    windows = None if windows_hz is None else [
        (2.0 * math.pi * a, 2.0 * math.pi * b) for a, b in windows_hz]
    roots = find_roots(cs.evaluate, n_modes=modes, omega_max=omega_max,
                       omega_scale=lowest_frequency_scale(layout, poles), guesses=guesses,
                       avoid=poles if poles.size else None, windows=windows,
                       isolate=cs.isolate)
    problems = list(roots.problems)
    mode_list: list = []
    if roots.omegas.size:
        mode_list, notes = exact_modes(layout, cs, roots.omegas, roots.multiplicity, n_samples)
        problems.extend(notes)
    return ModalResult(
        modes=tuple(mode_list),
        method="exact",
        count_verified=roots.verified,
        count_limit_rad_s=roots.limit,
        count_at_limit=roots.count_at_limit,
        vehicles_on_deck=tuple(v.id for v in layout.vehicles),
        vehicles_left_out={lo.id: lo.reason for lo in layout.left_out},
        wheels_on_ground=tuple(f"{vid}:{w}" for vid, w in layout.wheel_on_ground()),
        problems=tuple(problems),
        evaluations=roots.evaluations,
        warm_started=guesses is not None,
    )
