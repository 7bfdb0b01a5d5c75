"""OMA sees the moments the deck rang hardest: the identifier's excitation profile and the
monitor's excitation-weighted window mean."""

from __future__ import annotations

import numpy as np
import pytest

from bridge_modal import oma, twin
from bridge_modal.io.identified import identified_statuses, parse_identified
from bridge_modal.monitoring import PredictionHistory
from bridge_modal.oma import IdentifiedMode, excitation_profile
from bridge_modal.twin.model_view import loaded_frequencies
from conftest import ROOT


def test_profile_is_the_band_limited_mean_square_per_block():
    fs = 100.0
    t = np.arange(0, 10.0, 1 / fs)
    # 5 Hz in the band, loud in seconds 3–5; 40 Hz out of the band, everywhere.
    amp = np.where((t >= 3) & (t < 6), 3.0, 1.0)
    acc = np.column_stack([amp * np.sin(2 * np.pi * 5 * t) + 2 * np.sin(2 * np.pi * 40 * t),
                           amp * np.sin(2 * np.pi * 5 * t)])
    p = excitation_profile(acc, fs, f_min_hz=2.0, f_max_hz=20.0)
    assert p.shape == (10,)
    # Oracle: two channels of a unit (or 3×) sine have mean square 2 × ½ (or 2 × 9/2).
    assert np.allclose(p[[1, 7, 8]], 1.0, rtol=0.03)
    assert np.allclose(p[[3, 4]], 9.0, rtol=0.03)


def test_weighted_window_mean_is_the_integral_of_weight_times_prediction():
    h = PredictionHistory(1e4)
    for t, f in ((0.0, 1.0), (3.5, 2.0), (7.2, 3.0)):
        h.add(t, (f,))
    weights = [1, 1, 1, 5, 5, 5, 1, 1, 1]
    w = h.window(1.0, 10.0, (1.0, weights))
    # Oracle: a fine midpoint rule of ∫ f w dt / ∫ w dt.
    tt = 1.0 + (np.arange(900_000) + 0.5) * 1e-5
    f = np.where(tt < 3.5, 1.0, np.where(tt < 7.2, 2.0, 3.0))
    ww = np.array(weights, float)[np.minimum((tt - 1.0).astype(int), 8)]
    assert w.mean_hz[0] == pytest.approx(float((f * ww).sum() / ww.sum()), rel=1e-9)
    assert w.weighting == "excitation" and w.layouts == 3
    assert h.window(1.0, 10.0).weighting == "time"


def test_profile_round_trips_and_a_malformed_one_is_ignored():
    mode = IdentifiedMode(4.2, 0.01, 0.003, 0.001, 0.98, (1.0, -0.5), 20)
    sts = identified_statuses("/x", 0, 10 * 10**9, [mode], ["a", "b"], 60.0, (), (1.0, 2.0),
                              [1.0, 2.5, 0.5], 1.0)
    win = parse_identified(sts)
    assert win.weights == (1.0, (1.0, 2.5, 0.5))
    # Too long for the window, negative, or all zero: not used (time weighting instead).
    for bad in ([1.0] * 30, [1.0, -1.0], [0.0, 0.0]):
        sts = identified_statuses("/x", 0, 10 * 10**9, [mode], ["a", "b"], 60.0, (),
                                  (1.0, 2.0), bad, 1.0)
        assert parse_identified(sts).weights is None


def test_flowing_traffic_is_identified_near_the_excitation_weighted_prediction():
    # Heavy trucks lower mode 1 by several per cent while they cross, which is when the deck
    # rings hardest: each identified frequency sits nearer the energy-weighted mean of the
    # exact loaded frequency than its time mean (on this run, mode 1 is 5 % below the time
    # mean and 2 % from the weighted one).
    run = twin.load_run(dict(
        bridge=dict(spans=[25.0, 30.0, 25.0], flexural_rigidity=7.9586e10,
                    mass_per_length=2.0e4),
        vehicle_classes=str(ROOT / "config" / "vehicle_classes.yaml"),
        traffic=dict(vehicles_per_minute=5.0, classes=dict(car=0.6, van=0.2, anchor_truck=0.15,
                                                           paper_truck=0.05),
                     speed_m_s=[12.0, 25.0]),
        sensors=[dict(name=f"a{i}", x=x) for i, x in enumerate([12.5, 33.0, 47.0, 67.5])],
        duration_s=600.0, sample_rate_hz=50.0, damping_ratio=0.015, roughness="B",
        ambient="default", seed=2002, noise={"acceleration_m_s2_per_sqrt_hz": 2e-5}))
    resp = twin.simulate(run)
    t = np.arange(0.5, 600.0, 1.0)
    exact = loaded_frequencies(run, t, 3)                # the exact solver, second by second
    profile = excitation_profile(resp.acceleration_m_s2, 50.0, f_min_hz=2.0,
                                 f_max_hz=20.0)[:600]
    # The classic single-band SSI: the claim is about the weighting. (On this run a paper
    # truck splits mode 1 into 4.02 and 4.50 Hz; the sub-band default finds each weakly and,
    # without a model, reports neither.)
    modes = oma.identify(resp.acceleration_m_s2, 50.0, f_min_hz=2.0, f_max_hz=20.0,
                         bands="single")
    for k in range(3):
        time_mean = float(exact[:, k].mean())
        weighted = float(np.sum(profile * exact[:, k]) / np.sum(profile))
        f = min((m.frequency_hz for m in modes), key=lambda x: abs(x - weighted))
        assert abs(f - weighted) < 0.02 * weighted
        assert abs(f - weighted) < 0.6 * abs(f - time_mean), (k, f, weighted, time_mean)
    assert float(np.sum(profile * exact[:, 0]) / np.sum(profile)) < 0.98 * exact[:, 0].mean()
