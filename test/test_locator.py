"""Where and how much: the exact sensitivities of each frequency to each span's EI against
closed forms and the independent FE, and the per-span locator on shifts with a known truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_modal.core.fe import solve_fe
from bridge_modal.core.model import Bridge, Scenario
from bridge_modal.core.sensitivity import ei_sensitivities
from bridge_modal.errors import BridgeModalError
from bridge_modal.monitoring.locator import SpanLocator

THREE = Bridge((25.0, 30.0, 25.0), 7.9586e10, 2.0e4)
UNEQUAL = Bridge((20.0, 34.0, 27.0), (6e10, 9e10, 7e10), (1.8e4, 2.2e4, 2.0e4))


def test_one_span_is_one_half_and_every_row_sums_to_one_half():
    # Closed forms: f ∝ √EI for one span; scaling every EI by (1 + ε) scales every f by
    # √(1 + ε), so each row of ∂ ln f / ∂ ln EI sums to ½.
    S1 = ei_sensitivities(Scenario(Bridge((30.0,), 7.9586e10, 2.0e4)), 4)
    assert S1 == pytest.approx(np.full((4, 1), 0.5), abs=1e-7)
    S = ei_sensitivities(Scenario(UNEQUAL), 6)
    assert S.sum(axis=1) == pytest.approx(np.full(6, 0.5), abs=1e-7)
    assert np.all(S >= 0)
    # A symmetric bridge: the outer spans move every mode alike.
    S3 = ei_sensitivities(Scenario(THREE), 5)
    assert S3[:, 0] == pytest.approx(S3[:, 2], abs=1e-7)


def _fe_differences(observe, h: float = 1e-3) -> np.ndarray:
    """∂ observe(bridge) / ∂ ln EI_s of the UNEQUAL bridge by central differences (step h),
    ``observe`` reading the independent FE solver: (rows, spans)."""
    ei = np.array(UNEQUAL.flexural_rigidity)
    cols = []
    for s in range(3):
        o = []
        for sign in (1, -1):
            e = ei.copy()
            e[s] *= 1 + sign * h
            o.append(observe(Bridge(UNEQUAL.spans, tuple(e), UNEQUAL.mass_per_length)))
        cols.append((o[0] - o[1]) / (math.log1p(h) - math.log1p(-h)))
    return np.stack(cols, axis=1)


def test_sensitivities_agree_with_the_independent_fe():
    S = ei_sensitivities(Scenario(UNEQUAL), 5)
    fe = _fe_differences(lambda b: np.log(solve_fe(Scenario(b), modes=5,
                                                   max_element_length_m=0.25)
                                          .frequencies_hz[:5]))
    assert S == pytest.approx(fe, abs=2e-3)


def _locate(S, theta, sigma, windows, seed):
    rng = np.random.default_rng(seed)
    loc = SpanLocator(S)
    e = None
    for i in range(windows):
        d = S @ np.log1p(np.asarray(theta)) + rng.normal(0, sigma, S.shape[0])
        e = loc.update(600.0 * i, d, np.full(S.shape[0], sigma))
    return e


def test_a_loss_of_an_identifiable_span_is_named_sized_and_covered():
    S = ei_sensitivities(Scenario(UNEQUAL), 5)
    truth = np.array([0.0, -0.02, 0.0])
    inside, named = 0, 0
    for seed in range(40):
        e = _locate(S, truth, 0.003, 48, seed)
        named += e.attribution == "span" and e.spans[:1] == (1,)
        est, sd = np.array(e.change_percent), np.array(e.std_percent)
        inside += bool(np.all(np.abs(est - truth * 100) <= 2 * sd))
    assert named >= 38
    # The posterior ±2σ holds the truth about as often as it says (95 %; forty draws).
    assert inside >= 33


def test_healthy_shifts_name_no_span():
    S = ei_sensitivities(Scenario(UNEQUAL), 5)
    calls = sum(_locate(S, [0.0, 0.0, 0.0], 0.003, 48, seed).attribution != "none"
                for seed in range(40))
    assert calls <= 2


def test_a_healthy_bridge_looked_at_every_window_is_named_at_most_as_often_as_stated():
    # Ville's inequality: with the evidence accumulating (no forgetting), the mixture Bayes
    # factor is a martingale under no change, so P(it ever reaches 1/α) ≤ α however many
    # windows are looked at. 100 healthy runs of 60 windows at α = 0.1: at most 10 expected;
    # 17 is 2.3σ of Binomial(100, 0.1) above that. A fixed 3σ rule looked at every window
    # (χ²_null − χ²_best > 9, the locator's earlier call) crosses far more often.
    S = ei_sensitivities(Scenario(UNEQUAL), 4)
    rng = np.random.default_rng(12)
    ever, ever_fixed = 0, 0
    for _ in range(100):
        # A prior of the noise's order (1 %) makes the bound nearly tight; the default 10 %
        # is further inside it.
        loc = SpanLocator(S, half_life_windows=1e12, false_call_probability=0.1,
                          prior_percent=1.0)
        named = fixed = False
        for i in range(60):
            e = loc.update(600.0 * i, rng.normal(0, 0.003, 4), np.full(4, 0.003))
            named |= e.attribution != "none"
            fixed |= _null_minus_best(loc) > 9.0
        ever += named
        ever_fixed += fixed
    assert ever <= 17
    assert ever_fixed > ever


def _null_minus_best(loc) -> float:
    """χ²_null − the best one-span χ² on the locator's evidence so far (linear model)."""
    dbar = loc._wd / loc._w
    C = loc._cov / np.outer(loc._w, loc._w)
    Ci = np.linalg.inv(C)
    return float(dbar @ Ci @ dbar) - min(loc._one_span(s, np.arange(dbar.size), dbar, Ci)[0]
                                         for s in range(loc.S.shape[1]))


def test_spans_the_modes_cannot_tell_apart_are_named_together():
    S = ei_sensitivities(Scenario(THREE), 4)
    e = _locate(S, [-0.03, 0.0, 0.0], 0.002, 48, 1)
    assert e.attribution == "span" and set(e.spans) == {0, 2}
    assert e.identifiability.indistinct == ((0, 2),)
    assert "indistinguishable" in e.text and "spans 0+2 together" in e.group_text
    # What they can tell: the pair's change together, here the loss of span 0.
    together = float(e.group_text.split("together ")[1].split(" ±")[0])
    assert together == pytest.approx(-3.0, abs=0.6)


def test_a_uniform_shift_is_a_pattern_no_single_span_explains():
    # Every span 3 % softer (as a temperature rise would do): no one span's loss has this
    # pattern across the modes.
    S = ei_sensitivities(Scenario(UNEQUAL), 5)
    e = _locate(S, [-0.03, -0.03, -0.03], 0.002, 48, 2)
    assert e.attribution == "pattern" and "no single-span" in e.text


def test_bad_locator_input_names_the_field():
    S = ei_sensitivities(Scenario(UNEQUAL), 3)
    with pytest.raises(BridgeModalError, match="half_life_windows"):
        SpanLocator(S, half_life_windows=0)
    with pytest.raises(BridgeModalError, match="expected 3 shifts"):
        SpanLocator(S).update(0.0, [0.0, 0.0], [1.0, 1.0])
    with pytest.raises(BridgeModalError, match="modes"):
        ei_sensitivities(Scenario(UNEQUAL), 0)


def test_a_call_stands_only_when_made_in_two_of_the_last_three_windows():
    # The tracker, as the monitor feeds it (against the bare model): healthy windows with a
    # 0.05 % scatter, then the middle span 3 % softer (its frequencies from the exact solver).
    from bridge_modal import solve
    from bridge_modal.monitoring.locator import SpanTracker
    bare = np.array(solve(Scenario(UNEQUAL), modes=4).frequencies_hz)
    ei = list(UNEQUAL.flexural_rigidity)
    ei[1] *= 0.97
    hurt = np.array(solve(Scenario(Bridge(UNEQUAL.spans, tuple(ei), UNEQUAL.mass_per_length)),
                          modes=4).frequencies_hz)
    rng = np.random.default_rng(4)
    # A permissive call rule (odds of 3:1 suffice) so that the healthy windows make
    # single-window calls for the persistence to hold back.
    tr = SpanTracker(UNEQUAL, 4, false_call_probability=0.3)
    calls, raw = [], []
    for i in range(12):
        f = (bare if i < 8 else hurt) * (1 + rng.normal(0, 5e-4, 4))
        e = tr.window(600.0 * i, 600.0 * (i + 1), f, bare)
        calls.append(e.attribution)
        raw.append(tr._calls[-1][0])
        if raw[-1] != "none" and e.attribution == "none":
            assert "candidate" in e.text
    # Every call reported was made in at least two of the last three windows ...
    for i, c in enumerate(calls):
        if c != "none":
            assert sum(r == c for r in raw[max(0, i - 2):i + 1]) >= 2
    # ... a single-window call on the healthy bridge stays a candidate, the loss is called.
    assert "span" not in calls[:8] and "span" in raw[:8]
    assert calls[-3:] == ["span"] * 3 and tr.last.spans[0] == 1


def test_a_large_loss_is_sized_by_the_exact_model_where_first_order_fails():
    # The middle span 8 % softer; the shifts are the exact solver's frequencies of that
    # bridge (the truth is the EI put in), with a small, well-averaged scatter. To first order
    # the shift pattern is off by ~θ², far beyond that scatter: the linear fit calls a pattern
    # (or misses the size); Gauss–Newton on the exact model names span 1 and sizes it.
    from bridge_modal import solve
    from bridge_modal.core.sensitivity import SpanResponse
    bare = np.log(solve(Scenario(UNEQUAL), modes=5).frequencies_hz)
    ei = list(UNEQUAL.flexural_rigidity)
    ei[1] *= 0.92
    hurt = np.log(solve(Scenario(Bridge(UNEQUAL.spans, tuple(ei), UNEQUAL.mass_per_length)),
                        modes=5).frequencies_hz)
    S = ei_sensitivities(Scenario(UNEQUAL), 5)
    rng = np.random.default_rng(4)
    noise = rng.normal(0, 2e-4, (48, 5))
    exact = SpanLocator(S, response=SpanResponse(Scenario(UNEQUAL), 5))
    linear = SpanLocator(S)
    for i in range(48):
        d = hurt - bare + noise[i]
        e_exact = exact.update(600.0 * i, d, np.full(5, 2e-4))
        e_lin = linear.update(600.0 * i, d, np.full(5, 2e-4))
    assert e_exact.attribution == "span" and e_exact.spans == (1,), e_exact.text
    assert e_exact.one_span_percent == pytest.approx(-8.0, abs=2 * e_exact.one_span_std_percent)
    assert abs(e_exact.change_percent[1] + 8.0) <= 2 * e_exact.std_percent[1]
    assert not (e_lin.attribution == "span" and
                abs(e_lin.one_span_percent + 8.0) <= 2 * e_lin.one_span_std_percent), e_lin.text
    assert exact.response_problem == ""


def test_the_exact_span_response_matches_the_solver_between_its_lattice_points():
    from bridge_modal import solve
    from bridge_modal.core.sensitivity import SpanResponse
    r = SpanResponse(Scenario(UNEQUAL), 4)
    theta = np.array([-0.0311, 0.0047, -0.0523])       # off the 0.002 lattice
    g, J = r(theta)
    ei = tuple(np.array(UNEQUAL.flexural_rigidity) * np.exp(theta))
    want = np.log(np.array(solve(Scenario(Bridge(UNEQUAL.spans, ei, UNEQUAL.mass_per_length)),
                                 modes=4).frequencies_hz) /
                  np.array(solve(Scenario(UNEQUAL), modes=4).frequencies_hz))
    assert g == pytest.approx(want, abs=2e-6)
    assert J.shape == (4, 3) and J.sum(axis=1) == pytest.approx(np.full(4, 0.5), abs=1e-6)
    n = r.solves
    r(theta + 1e-4)                                      # the same lattice cell: no new solve
    assert r.solves == n
    with pytest.raises(BridgeModalError, match="theta"):
        r(np.array([0.0, np.nan, 0.0]))


def test_a_baseline_from_correlated_windows_is_trusted_less():
    # Two baselines of the same healthy bridge with the same per-window scatter: one from
    # independent windows, one from windows whose residuals run on from one to the next
    # (AR(1), 0.9 — as consecutive windows of one recording share its conditions). The mean
    # of the second is known far less well, and the locator's σ must say so.
    from bridge_modal import solve
    from bridge_modal.monitoring.baseline import TrainingSet, fit_baseline
    from bridge_modal.monitoring.locator import SpanTracker
    bare = np.array(solve(Scenario(UNEQUAL), modes=4).frequencies_hz)
    rng = np.random.default_rng(5)
    n = 120
    white = rng.normal(0, 1e-3, (n, 4))
    ar = np.zeros((n, 4))
    for i in range(1, n):
        ar[i] = 0.9 * ar[i - 1] + np.sqrt(1 - 0.81) * white[i]
    sds = []
    for e in (white, ar):
        b = fit_baseline(TrainingSet.of(600.0 * np.arange(1, n + 1), bare * (1 + e), None,
                                        [1, 2, 3, 4]), "mean")
        tracker = SpanTracker(UNEQUAL, 4)
        for i in range(150):             # enough windows that the reference's error shows
            est = tracker.window(1e6 + 600 * i, 1e6 + 600 * (i + 1), bare, bare, b, bare)
        sds.append(np.array(est.std_percent))
    # (1 + ρ)/(1 − ρ) = 19 at ρ = 0.9: the reference's variance grows ~19-fold, and it is most
    # of the total once ~100 effective windows have averaged the per-window part down.
    assert np.all(sds[1] > 2.0 * sds[0]), sds


# --- shapes at the sensors ------------------------------------------------------------------

SYMMETRIC_SENSORS = (12.5, 33.0, 47.0, 67.5)


def test_shape_coordinates_are_free_of_scale_and_sign_and_measure_the_tilt():
    # Closed form: one pinned span's modes are sin(nπx/L). At the reference the coordinates
    # are zero, whatever the scale and sign of the shape; a shape tilted by ε·v (v ⟂ u, unit)
    # sits at distance ε from it — the basis across u is orthonormal.
    from bridge_modal.core.sensitivity import ShapeBasis
    L, x = 30.0, np.array([4.0, 11.0, 19.0, 26.0])
    ref = np.sin(np.outer(x, np.arange(1, 4)) * math.pi / L)
    basis = ShapeBasis.of(ref, x)
    assert basis.rows == 3 * 3
    assert basis.coordinates(-2.5 * ref) == pytest.approx(np.zeros(9), abs=1e-12)
    u = ref[:, 0] / np.linalg.norm(ref[:, 0])
    v = np.array([1.0, -1.0, 0.5, 0.25])
    v -= (v @ u) * u
    v /= np.linalg.norm(v)
    tilted = ref.copy()
    tilted[:, 0] = 7.0 * (u + 0.01 * v)
    r = basis.coordinates(tilted)
    assert np.linalg.norm(r[:3]) == pytest.approx(0.01, rel=1e-12)
    assert r[3:] == pytest.approx(np.zeros(6), abs=1e-12)
    tilted[:, 1] = np.nan                                 # mode 2 not found in this window
    assert np.all(np.isnan(basis.coordinates(tilted)[3:6]))
    with pytest.raises(BridgeModalError, match="sensors"):
        ShapeBasis.of(ref[:1], x[:1])


def test_shape_sensitivities_agree_with_the_independent_fe():
    # The exact solver's ∂(shape coordinates)/∂ln EI against central differences of the FE
    # solver's shapes (another discretisation, another eigensolver), same basis.
    from bridge_modal.core.results import deflections_at
    from bridge_modal.core.sensitivity import ShapeBasis, observation_jacobian
    x = (10.0, 30.0, 45.0, 66.0)
    fe0 = solve_fe(Scenario(UNEQUAL), modes=4, max_element_length_m=0.5, n_samples=801)
    basis = ShapeBasis.of(deflections_at(fe0.modes[:4], x), x)
    J = observation_jacobian(Scenario(UNEQUAL), 4, basis)[4:]
    fe = _fe_differences(lambda b: basis.coordinates(deflections_at(
        solve_fe(Scenario(b), modes=4, max_element_length_m=0.5, n_samples=801).modes[:4], x)))
    assert np.max(np.abs(J)) > 0.1                       # the shapes do move
    assert J == pytest.approx(fe, abs=5e-3)


def _exact_window(bridge, sensors, rng, sd_f, sd_shape):
    """The exact frequencies (Hz) and shapes at ``sensors`` of ``bridge``, with noise."""
    from bridge_modal import solve
    from bridge_modal.core.results import deflections_at
    r = solve(Scenario(bridge), modes=4, n_samples=801)
    f = np.array(r.frequencies_hz[:4]) * (1 + rng.normal(0, sd_f, 4))
    sh = deflections_at(r.modes[:4], sensors)
    sh = sh / np.max(np.abs(sh), axis=0) + rng.normal(0, sd_shape, sh.shape)
    return f, sh


def test_shapes_tell_the_symmetric_outer_spans_apart():
    # The symmetric bridge, its first outer span 2 % softer (the truth: the exact solver's
    # modes of that bridge, with per-window scatter as identified under traffic: 0.1 % in
    # frequency, 0.5 % of the peak in shape). Frequencies alone name "span 0 or span 2";
    # the shapes at four symmetric sensors name span 0 and size it.
    from bridge_modal import solve
    from bridge_modal.monitoring.locator import SpanTracker
    ei = [THREE.flexural_rigidity[0]] * 3
    ei[0] *= 0.98
    hurt = Bridge(THREE.spans, tuple(ei), THREE.mass_per_length)
    bare = np.array(solve(Scenario(THREE), modes=4).frequencies_hz)
    rng = np.random.default_rng(11)
    with_shapes, without = SpanTracker(THREE, 4), SpanTracker(THREE, 4)
    for i in range(24):
        f, sh = _exact_window(hurt, SYMMETRIC_SENSORS, rng, 1e-3, 5e-3)
        a = with_shapes.window(600.0 * i, 600.0 * (i + 1), f, bare, shapes=sh,
                               positions_m=SYMMETRIC_SENSORS)
        b = without.window(600.0 * i, 600.0 * (i + 1), f, bare)
    assert b.attribution == "span" and b.spans == (0, 2), b.text
    assert a.attribution == "span" and a.spans == (0,), a.text
    assert abs(a.one_span_percent + 2.0) <= 2 * a.one_span_std_percent + 0.1
    assert abs(a.one_span_percent / a.one_span_std_percent) > 3
    st = {kv["key"]: kv["value"] for kv in with_shapes.status("m")["values"]}
    assert st["shapes"] == "at sensors 12.5,33,47,67.5 m, against the model"
    assert st["indistinct_spans"] == ""


def test_a_healthy_bridge_with_shapes_names_no_span_and_moved_sensors_bring_none():
    from bridge_modal import solve
    from bridge_modal.monitoring.locator import SpanTracker
    bare = np.array(solve(Scenario(THREE), modes=4).frequencies_hz)
    rng = np.random.default_rng(12)
    t = SpanTracker(THREE, 4)
    calls = []
    for i in range(24):
        f, sh = _exact_window(THREE, SYMMETRIC_SENSORS, rng, 1e-3, 5e-3)
        calls.append(t.window(600.0 * i, 600.0 * (i + 1), f, bare, shapes=sh,
                              positions_m=SYMMETRIC_SENSORS).attribution)
    assert calls.count("none") == 24
    n = int(np.sum(t.locator._w > 0))
    f, sh = _exact_window(THREE, SYMMETRIC_SENSORS, rng, 1e-3, 5e-3)
    t.window(600.0 * 24, 600.0 * 25, f, bare, shapes=sh, positions_m=(1.0, 2.0, 3.0, 4.0))
    assert "its shapes left out" in t.shape_note
    assert int(np.sum(t.locator._w > 0)) == n            # the same rows: no new kind
