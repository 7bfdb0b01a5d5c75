"""The digital twin against oracles from outside it: a published VBI benchmark, the exact
frequency-domain solver, closed-form beam statics, energy conservation, ISO 8608, and its own
numpy reference loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize
import scipy.signal

from bridge_modal import Bridge, Scenario, solve, twin
from bridge_modal.io.scenario import load_vehicle_classes
from bridge_modal.twin import vbi
from bridge_modal.twin.deck import build_deck
from bridge_modal.twin.excitation import ISO_GD_N0_M3, road_profiles
from conftest import ROOT

CLASSES = load_vehicle_classes(ROOT / "config" / "vehicle_classes.yaml")
THREE_SPAN = dict(spans=[25.0, 30.0, 25.0], flexural_rigidity=7.9586e10, mass_per_length=2.0e4)

# VBI-2D's "sprung vehicle" verification case (monitoring-facts.md): a half-car with 1 kg wheels,
# 1e10 N/m tyres and a 0.1 m wheelbase stands in for the sprung mass, the spring split in two.
VBI2D_BEAM = dict(spans=[25.0], flexural_rigidity=35e9 * 1.3901, mass_per_length=18358.0)
SPRUNG = dict(wheel_mass_1=1.0, wheel_mass_2=1.0, body_mass=5750.0,
              body_pitch_inertia=5750.0 * 0.05 ** 2, suspension_stiffness_1=797.5e3,
              suspension_stiffness_2=797.5e3, tyre_stiffness_1=1e10, tyre_stiffness_2=1e10,
              wheelbase=0.1, cg_fraction=0.5)
VBI2D_PEAK_MM = -0.41855


def vbi2d_run(dt: float = 1e-3, element_length_m: float | None = None) -> dict:
    """The VBI-2D case: front wheel at x = 0 at t = 0, 25 m/s, undamped, gravity, 1 s."""
    run = dict(bridge=VBI2D_BEAM,
               vehicles=[dict(id="sprung", x=-0.1, speed_m_s=25.0, **SPRUNG)],
               sensors=[dict(name="mid", x=12.5)], duration_s=1.0, sample_rate_hz=1.0 / dt,
               time_step_s=dt, damping_ratio=0.0, anti_alias=False, approach_m=0.0)
    if element_length_m:
        run["element_length_m"] = element_length_m
    return run


def test_vbi2d_sprung_mass_crossing_peak_deflection():
    resp = twin.simulate(twin.load_run(vbi2d_run()))
    peak_mm = resp.deflection_m[:, 0].min() * 1e3
    assert peak_mm == pytest.approx(VBI2D_PEAK_MM, rel=5e-3)
    # Tighter than the issue asks: the half-car stand-in is 0.03 % off by itself.
    assert peak_mm == pytest.approx(VBI2D_PEAK_MM, rel=1e-3)
    # The vehicle is on the deck for the whole second; before it the deck is at rest.
    assert resp.deflection_m[0, 0] == 0.0


def test_vbi2d_converges_in_time_step_and_mesh():
    peaks = [twin.simulate(twin.load_run(vbi2d_run(dt))).deflection_m[:, 0].min()
             for dt in (4e-3, 2e-3, 1e-3, 5e-4)]
    d = np.abs(np.diff(peaks))
    assert d[0] > d[1] > d[2]                      # each halving changes it less
    assert abs(peaks[-1] * 1e3 - VBI2D_PEAK_MM) < 1e-3 * abs(VBI2D_PEAK_MM)
    meshes = [twin.simulate(twin.load_run(vbi2d_run(1e-3, 25.0 / n))).deflection_m[:, 0].min()
              for n in (4, 8, 16, 32)]
    dm = np.abs(np.diff(meshes))
    assert dm[0] > dm[1] > dm[2]
    assert dm[2] < 1e-4 * abs(meshes[-1])


def _parked_run(**over) -> dict:
    vehicles = [dict(id="truck", x=10.0, speed_m_s=0.0, **CLASSES["anchor_truck"]),
                dict(id="van", x=38.0, speed_m_s=0.0, **CLASSES["van"]),
                dict(id="heavy", x=60.0, speed_m_s=0.0, **CLASSES["paper_truck"])]
    run = dict(bridge=THREE_SPAN, vehicles=vehicles,
               sensors=[dict(name=f"s{i}", x=x) for i, x in
                        enumerate([8.0, 17.0, 33.0, 47.0, 68.0])],
               duration_s=2100.0, sample_rate_hz=50.0, damping_ratio=0.002,
               ambient={"end_s": 1800.0}, seed=1)
    run.update(over)
    return run


@pytest.fixture(scope="module")
def parked():
    run = twin.load_run(_parked_run())
    resp = twin.simulate(run)
    scen = Scenario(Bridge(**THREE_SPAN), tuple(tv.vehicle for tv in run.vehicles))
    exact = [m for m in solve(scen, max_frequency_hz=12.0).modes
             if m.bridge_energy_fraction > 0.3]
    return run, resp, exact


def _peak(f: np.ndarray, p: np.ndarray, near: float, rel: float = 0.03) -> float:
    band = np.flatnonzero((f > near * (1 - rel)) & (f < near * (1 + rel)))
    i = band[np.argmax(p[band])]
    y0, y1, y2 = np.log(p[i - 1:i + 2])
    return float(f[i] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) * (f[1] - f[0]))


def lorentz_peak(f: np.ndarray, p: np.ndarray, near: float, rel: float = 0.02) -> float:
    """Centre (Hz) of a Lorentzian fitted to the PSD ``p`` around ``near``: it uses every bin
    of the resonance, so it scatters less than the highest bin."""
    band = (f > near * (1 - rel)) & (f < near * (1 + rel))
    ff, pp = f[band], p[band]
    i = int(np.argmax(pp))
    model = lambda x, a, fc, g, c: a / (1 + ((x - fc) / g) ** 2) + c  # noqa: E731
    popt, _ = scipy.optimize.curve_fit(model, ff, pp, p0=[pp[i], ff[i], near * 3e-3, pp.min()],
                                       maxfev=20000)
    return float(popt[1])


def test_parked_vehicles_ambient_peaks_at_the_exact_loaded_frequencies(parked):
    run, resp, exact = parked
    assert len(exact) >= 4
    ambient = resp.t_s < 1800.0
    f, p = scipy.signal.welch(resp.acceleration_m_s2[ambient], fs=50.0, nperseg=2 ** 13,
                              nfft=2 ** 18, axis=0)
    for mode in exact:
        # The estimate scatters by a few 1e-4 from seed to seed (30 min of a 0.2 %-damped
        # response); the twin itself is within 1e-4 (the free-decay test below).
        got = lorentz_peak(f, p.sum(axis=1), mode.frequency_hz)
        assert got == pytest.approx(mode.frequency_hz, rel=1e-3), mode.frequency_hz


def test_free_decay_peaks_and_damping(parked):
    run, resp, exact = parked
    decay = resp.t_s >= 1800.0
    a = resp.acceleration_m_s2[decay]
    win = scipy.signal.windows.hann(a.shape[0])[:, None]
    spec = np.abs(np.fft.rfft(a * win, n=2 ** 20, axis=0)) ** 2
    f = np.fft.rfftfreq(2 ** 20, 1 / 50.0)
    for mode in exact:
        # A free decay is deterministic: its peaks sit at the damped frequencies.
        got = _peak(f, spec.sum(axis=1), mode.frequency_hz)
        assert got == pytest.approx(mode.frequency_hz * math.sqrt(1 - 0.002 ** 2), rel=2e-4)
    # Damping from the envelope of each isolated bridge mode: the deck's modal damping acts on
    # the deck's share of the mode's energy (the vehicles are undamped), so ζ·share comes back.
    t = resp.t_s[decay] - 1800.0
    use = (t > 5.0) & (t < 60.0)
    for mode in exact[-2:]:
        fk = mode.frequency_hz
        sos = scipy.signal.butter(4, [fk * 0.97, fk * 1.03], btype="bandpass", fs=50.0,
                                  output="sos")
        env = np.abs(scipy.signal.hilbert(scipy.signal.sosfiltfilt(sos, a[:, 2])))
        slope = np.polyfit(t[use], np.log(env[use]), 1)[0]
        assert -slope / (2 * math.pi * fk) == pytest.approx(
            0.002 * mode.bridge_energy_fraction, rel=0.02)


def test_free_decay_of_the_bare_deck_gives_back_the_damping_ratio():
    run = twin.load_run(dict(bridge=THREE_SPAN, sensors=[dict(name="a", x=12.5)],
                             duration_s=200.0, sample_rate_hz=50.0,
                             damping_ratio=[0.01, 0.02, 0.015], ambient={"end_s": 100.0},
                             seed=2))
    resp = twin.simulate(run)
    t = resp.t_s - 100.0
    bare = solve(Scenario(Bridge(**THREE_SPAN)), modes=3).frequencies_hz
    for fk, zeta in zip(bare, (0.01, 0.02, 0.015)):
        # A band ten times the mode's own half-power width, so the filter does not shape the
        # decay; three time constants of it.
        sos = scipy.signal.butter(4, [fk * 0.9, fk * 1.1], btype="bandpass", fs=50.0,
                                  output="sos")
        x = scipy.signal.sosfiltfilt(sos, resp.acceleration_m_s2[:, 0])
        env = np.abs(scipy.signal.hilbert(x))
        use = (t > 5.0) & (t < 5.0 + 3.0 / (zeta * 2 * math.pi * fk))
        slope = np.polyfit(t[use], np.log(env[use]), 1)[0]
        assert -slope / (2 * math.pi * fk) == pytest.approx(zeta, rel=0.02), fk


def _beam_deflection(L: float, EI: float, a: float, x: float) -> float:
    """Simply supported beam, unit downward load at a: deflection at x (m/N, up positive)."""
    b = L - a
    if x <= a:
        return -b * x * (L * L - b * b - x * x) / (6 * EI * L)
    return -a * (L - x) * (L * L - a * a - (L - x) ** 2) / (6 * EI * L)


def test_static_deflection_under_a_parked_vehicle_is_the_beam_solution():
    L, EI = 25.0, 35e9 * 1.3901
    v = CLASSES["anchor_truck"]
    x1 = 7.0
    run = twin.load_run(dict(bridge=VBI2D_BEAM, vehicles=[dict(id="t", x=x1, speed_m_s=0.0, **v)],
                             sensors=[dict(name="a", x=5.0), dict(name="b", x=12.5),
                                      dict(name="c", x=20.0)],
                             duration_s=0.05, sample_rate_hz=200.0, damping_ratio=0.0))
    resp = twin.simulate(run)
    g = vbi.GRAVITY_M_S2
    s1 = v["cg_fraction"]
    p1 = g * (v["wheel_mass_1"] + (1 - s1) * v["body_mass"])
    p2 = g * (v["wheel_mass_2"] + s1 * v["body_mass"])
    for j, x in enumerate((5.0, 12.5, 20.0)):
        expected = p1 * _beam_deflection(L, EI, x1, x) + p2 * _beam_deflection(
            L, EI, x1 + v["wheelbase"], x)
        # Static equilibrium stays put: every sample equals it.
        assert resp.deflection_m[:, j] == pytest.approx(expected, rel=2e-4)


def test_two_span_static_deflection_vanishes_at_the_support_and_matches_three_moments():
    # Two equal spans with a point load P at a on span 1: the middle reaction R follows from
    # zero deflection at the middle support of the 2L simply supported beam.
    L, EI = 20.0, 5e10
    bridge = dict(spans=[L, L], flexural_rigidity=EI, mass_per_length=1.5e4)
    parked = dict(id="p", x=8.0, speed_m_s=0.0, **SPRUNG)
    run = twin.load_run(dict(bridge=bridge, vehicles=[parked],
                             sensors=[dict(name="a", x=8.05), dict(name="b", x=30.0)],
                             duration_s=0.02, sample_rate_hz=500.0, damping_ratio=0.0))
    resp = twin.simulate(run)
    P = vbi.GRAVITY_M_S2 * (5750.0 + 2.0)
    a = 8.05
    R = P * _beam_deflection(2 * L, EI, a, L) / _beam_deflection(2 * L, EI, L, L)
    for j, x in enumerate((8.05, 30.0)):
        expected = P * _beam_deflection(2 * L, EI, a, x) - R * _beam_deflection(2 * L, EI, L, x)
        assert resp.deflection_m[-1, j] == pytest.approx(expected, rel=2e-3)


def test_undamped_parked_run_keeps_its_energy():
    run = twin.load_run(_parked_run(duration_s=20.0, damping_ratio=0.0, ambient="none",
                                    initial_state="rest"))
    resp = twin.simulate(run)
    swing = np.ptp(resp.deflection_m)
    assert swing > 1e-4                               # it does move: released undeformed
    # Released at rest and undeformed with gravity on: total energy 0 for ever.
    ke_scale = 0.5 * 2e4 * 80.0 * np.abs(np.gradient(resp.deflection_m[:, 2], resp.t_s)).max() ** 2
    assert np.abs(resp.energy_j).max() < 1e-8 * ke_scale
    damped = twin.simulate(twin.load_run(_parked_run(duration_s=20.0, damping_ratio=0.02,
                                                     ambient="none", initial_state="rest")))
    e = damped.energy_j
    assert np.all(np.diff(e) <= 1e-9 * ke_scale) and e[-1] < -0.5 * ke_scale * 1e-3


def test_whole_span_damage_matches_the_exact_solver_with_that_span_softened():
    bridge = Bridge(**THREE_SPAN)
    deck = build_deck(bridge, modes_up_to_hz=80.0, damage_stretches_m=[(25.0, 55.0)])
    loss = 0.04
    K = np.diag(deck.omega_rad_s ** 2) - loss * deck.damage_g[0]
    got = np.sqrt(np.linalg.eigvalsh(K)[:5]) / (2 * math.pi)
    ei = list(bridge.flexural_rigidity)
    ei[1] *= 1 - loss
    exact = solve(Scenario(Bridge(bridge.spans, tuple(ei), bridge.mass_per_length)),
                  modes=5).frequencies_hz
    np.testing.assert_allclose(got, exact, rtol=1e-4)
    bare = solve(Scenario(bridge), modes=5).frequencies_hz
    np.testing.assert_allclose(deck.omega_rad_s[:5] / (2 * math.pi), bare, rtol=3e-6)  # FE, h⁴


def test_temperature_and_damage_move_the_simulated_frequency():
    # A warm deck (EI scaled by s) rings at √s times the frequency: the first mode of the
    # bare deck in free decay, at 5 °C and 35 °C with α = −2e-3/°C.
    def first_peak(temp: float, damage=None) -> float:
        run = dict(bridge=THREE_SPAN, sensors=[dict(name="a", x=12.5)], duration_s=400.0,
                   sample_rate_hz=20.0, damping_ratio=0.002, ambient={"end_s": 100.0},
                   temperature={"mean_c": temp, "reference_c": 20.0, "alpha_per_c": -2e-3},
                   seed=4)
        if damage:
            run["damage"] = damage
        resp = twin.simulate(twin.load_run(run))
        a = resp.acceleration_m_s2[resp.t_s >= 100.0, 0]
        spec = np.abs(np.fft.rfft(a * np.hanning(a.size), n=2 ** 20)) ** 2
        return _peak(np.fft.rfftfreq(2 ** 20, 1 / 20.0), spec, 4.26, rel=0.08)
    cold, warm = first_peak(5.0), first_peak(35.0)
    assert warm / cold == pytest.approx(math.sqrt((1 - 2e-3 * 15) / (1 + 2e-3 * 15)), rel=2e-4)
    damaged = first_peak(20.0, [dict(span=0, loss=0.1, start_s=0.0)])
    ei = [7.9586e10 * 0.9, 7.9586e10, 7.9586e10]
    exact = solve(Scenario(Bridge([25.0, 30.0, 25.0], ei, 2e4)), modes=1).frequencies_hz[0]
    assert damaged == pytest.approx(exact, rel=3e-4)


def test_iso_8608_profile_has_the_class_psd():
    rng = np.random.default_rng(3)
    prof = road_profiles("C", 0.0, 2000.0, 1, rng)
    f, p = scipy.signal.welch(prof.values_m[0], fs=1 / prof.dx_m, nperseg=2 ** 14)
    band = (f > 0.05) & (f < 1.0)
    # Gd(n)·(n/n0)² is flat at Gd(n0) for a class-C road (256e-6 m³).
    level = np.median(p[band] * (f[band] / 0.1) ** 2)
    assert level == pytest.approx(ISO_GD_N0_M3["C"], rel=0.1)


def test_compiled_step_loop_equals_the_numpy_reference():
    if vbi.KERNEL != "compiled":
        pytest.skip("the compiled kernel is not built")
    run = twin.load_run(dict(
        bridge=THREE_SPAN, vehicle_classes=str(ROOT / "config" / "vehicle_classes.yaml"),
        vehicles=[
            dict(id="t", x=-12.0, speed_m_s=20.0, **{"class": "anchor_truck"},
                 suspension_damping_1=1e4, suspension_damping_2=2e4),
            dict(id="c", x=85.0, speed_m_s=-25.0, **{"class": "car"}),
            dict(id="p", x=30.0, speed_m_s=0.0, **{"class": "van"})],
        sensors=[dict(name="a", x=12.0), dict(name="b", x=40.0)], duration_s=3.0,
        sample_rate_hz=100.0, damping_ratio=[0.01, 0.02], roughness="C", ambient="default",
        temperature={"mean_c": 10.0, "daily_amplitude_c": 8.0, "freezing_alpha_per_c": 0.01,
                     "freezing_c": 12.0},
        damage=[dict(span=1, from_m=10.0, to_m=14.0, loss=0.2, start_s=0.5, end_s=2.0)],
        approach_m=5.0, seed=9))
    c = twin.simulate(run, kernel="compiled")
    n = twin.simulate(run, kernel="numpy")
    assert (c.kernel, n.kernel) == ("compiled", "numpy")
    scale = np.abs(n.acceleration_m_s2).max()
    np.testing.assert_allclose(c.acceleration_m_s2, n.acceleration_m_s2, atol=1e-10 * scale)
    np.testing.assert_allclose(c.deflection_m, n.deflection_m,
                               atol=1e-10 * np.abs(n.deflection_m).max())
    np.testing.assert_allclose(c.energy_j, n.energy_j, atol=1e-9 * np.abs(n.energy_j).max())
