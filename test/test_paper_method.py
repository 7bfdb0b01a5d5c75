"""The counter-example of shared/reference/algorithms.md, on the paper's method as written
(bench/paper_method.py): a determinant sign scan misses roots that the count finds."""

from __future__ import annotations

import math
import sys

import numpy as np

from bridge_modal import solve
from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))
from paper_method import half_interval_roots  # noqa: E402


def test_sign_scan_misses_the_close_pair(scenario_ab):
    # A 0.001 Hz scan from 0.001 to 12 Hz: 9 sign changes for the 11 roots below 12 Hz.
    roots, _ = half_interval_roots(scenario_ab, 2 * math.pi * 12.0, 2 * math.pi * 0.001)
    ours = solve(scenario_ab, max_frequency_hz=12.0)
    assert ours.count_verified and len(ours.modes) == 11
    assert roots.size == 9
    # Every root the scan does find is one of ours; the pair 5e-5 Hz apart is what it loses.
    for w in roots:
        assert np.min(np.abs(ours.omegas_rad_s - w) / w) < 1e-6
    lost = [w for w in ours.omegas_rad_s if np.min(np.abs(roots - w) / w) > 1e-6]
    np.testing.assert_allclose(np.array(lost) / (2 * math.pi), [1.564181, 1.564231], atol=1e-6)
