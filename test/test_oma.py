"""Operational modal analysis against oracles from outside it: a 3-DOF system with known modes,
koma-python's SSI-cov on the same data, and the twin's parked traffic against the exact solver."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg

from bridge_modal import Bridge, Scenario, oma, solve, twin
from bridge_modal.errors import BridgeModalError
from conftest import ROOT

# A 3-DOF chain with modal damping: its modes are closed form (a 3×3 eigenproblem).
MASS = np.diag([1.0, 1.5, 2.0])
STIFF = np.array([[3e4, -1.5e4, 0.0], [-1.5e4, 2.5e4, -1e4], [0.0, -1e4, 1e4]])
ZETA = np.array([0.01, 0.02, 0.015])


def chain_response(n_samples: int = 60000, fs: float = 100.0, seed: int = 0):
    """Accelerations of the chain under independent white-noise forces, sampled exactly (the
    state transition over one sample is the matrix exponential); and its true modes."""
    w2, V = scipy.linalg.eigh(STIFF, MASS)
    wn = np.sqrt(w2)
    C = MASS @ V @ np.diag(2 * ZETA * wn) @ V.T @ MASS
    n = 3
    Minv = np.linalg.inv(MASS)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ STIFF, -Minv @ C]])
    Ad = scipy.linalg.expm(A / fs)
    Bd = np.linalg.solve(A, Ad - np.eye(2 * n)) @ np.vstack([np.zeros((n, n)), Minv])
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n_samples, n))
    x = np.zeros(2 * n)
    acc = np.empty((n_samples, n))
    for t in range(n_samples):
        acc[t] = (A @ x)[n:] + Minv @ u[t]
        x = Ad @ x + Bd @ u[t]
    return acc, wn / (2 * np.pi), V


@pytest.fixture(scope="module")
def chain():
    return chain_response()


def test_identifies_the_closed_form_modes_of_a_chain(chain):
    acc, f_true, V = chain
    modes = oma.identify(acc, 100.0, f_min_hz=2.0, f_max_hz=40.0)
    assert len(modes) == 3
    for m, f, z, v in zip(modes, f_true, ZETA, V.T):
        assert m.frequency_hz == pytest.approx(f, rel=2e-3)
        assert m.damping_ratio == pytest.approx(z, rel=0.25)
        assert abs(m.frequency_hz - f) < 4 * m.frequency_std_hz        # an honest uncertainty
        assert m.mpc > 0.95
        # Accelerations are proportional to displacements in a mode: the shape is V's column.
        assert np.dot(m.shape, v) ** 2 / (np.dot(m.shape, m.shape) * np.dot(v, v)) > 0.99
    assert [m.frequency_hz for m in modes] == sorted(m.frequency_hz for m in modes)


def test_agrees_with_koma_covssi_on_the_same_data(chain):
    koma_oma = pytest.importorskip("koma.oma")
    acc, f_true, _ = chain
    i, orders = 20, np.arange(2, 41, 2)
    lam, phi, order = koma_oma.covssi(acc, 100.0, i, orders, showinfo=False)
    lam_s, _phi_s, _o, _idx = koma_oma.find_stable_poles(
        lam, phi, order, 3, stabcrit={"freq": 0.01, "damping": 0.1, "mac": 0.05},
        valid_range={"freq": [2 * np.pi * 2.0, 2 * np.pi * 40.0], "damping": [0, 0.15]})
    fk = np.abs(lam_s) / (2 * np.pi)
    ours = oma.identify(acc, 100.0, f_min_hz=2.0, f_max_hz=40.0, block_rows=i, max_order=40)
    for m, f in zip(ours, f_true):
        near = fk[np.abs(fk - f) < 0.03 * f]
        assert near.size >= 5
        assert m.frequency_hz == pytest.approx(float(np.median(near)), rel=1e-3)


def test_parked_traffic_on_the_twin_is_identified_at_the_exact_loaded_frequencies():
    from bridge_modal.io.scenario import load_vehicle_classes
    cls = load_vehicle_classes(ROOT / "config" / "vehicle_classes.yaml")
    spans = dict(spans=[25.0, 30.0, 25.0], flexural_rigidity=7.9586e10, mass_per_length=2.0e4)
    vehicles = [dict(id="truck", x=10.0, speed_m_s=0.0, **cls["anchor_truck"]),
                dict(id="van", x=38.0, speed_m_s=0.0, **cls["van"]),
                dict(id="heavy", x=60.0, speed_m_s=0.0, **cls["paper_truck"])]
    run = twin.load_run(dict(bridge=spans, vehicles=vehicles,
                             sensors=[dict(name=f"s{j}", x=x) for j, x in
                                      enumerate([8.0, 17.0, 33.0, 47.0, 68.0])],
                             duration_s=900.0, sample_rate_hz=50.0, damping_ratio=0.005,
                             ambient="default", seed=1,
                             noise={"acceleration_m_s2_per_sqrt_hz": 2e-5}))
    resp = twin.simulate(run)
    modes = oma.identify(resp.acceleration_m_s2, 50.0, f_max_hz=20.0)
    exact = solve(Scenario(Bridge(**spans), tuple(tv.vehicle for tv in run.vehicles)),
                  max_frequency_hz=20.0)
    found = 0
    for m in exact.modes:
        if m.bridge_energy_fraction < 0.3:
            continue
        near = [o for o in modes if abs(o.frequency_hz / m.frequency_hz - 1) < 0.01]
        assert near, m.frequency_hz
        assert near[0].frequency_hz == pytest.approx(m.frequency_hz, rel=2e-3)
        found += 1
    assert found == 5


@pytest.mark.parametrize("acc, words", [
    (np.full((500, 2), np.nan), ["channel(s) [0, 1]", "NaN"]),
    (np.column_stack([np.random.default_rng(1).standard_normal(500), np.zeros(500)]),
     ["channel(s) [1]", "constant"]),
    (np.ones((20, 2)), ["samples", "(20, 2)"]),
])
def test_bad_windows_are_named(acc, words):
    with pytest.raises(BridgeModalError) as info:
        oma.identify(acc, 50.0)
    for w in words:
        assert w in str(info.value)


def test_unknown_option_is_named():
    with pytest.raises(BridgeModalError, match="unknown option 'orders'"):
        oma.identify(np.random.default_rng(0).standard_normal((1000, 2)), 50.0, orders=10)


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bridge_modal", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)


def test_identify_cli_reads_npy_csv_and_a_twin_bag(chain, tmp_path):
    acc, f_true, _ = chain
    np.save(tmp_path / "a.npy", acc[:30000])
    np.savetxt(tmp_path / "a.csv", acc[:30000], delimiter=",")
    outs = []
    for name in ("a.npy", "a.csv"):
        r = cli("identify", str(tmp_path / name), "--rate", "100", "--f-min", "2", "--json")
        assert r.returncode == 0, r.stderr
        data = json.loads(r.stdout)
        assert set(data["modes"][0]) >= {"frequency_hz", "damping_ratio", "frequency_std_hz",
                                         "mpc"}
        outs.append([m["frequency_hz"] for m in data["modes"]])
        np.testing.assert_allclose(outs[-1], f_true, rtol=5e-3)
    np.testing.assert_allclose(outs[0], outs[1], rtol=1e-9)
    # A bag with sensor_msgs/Imu topics: the rate comes from the stamps.
    r = cli("identify", str(ROOT / "bags" / "4_twin_healthy_three_span.mcap"), "--f-max", "20",
            "--json")
    assert r.returncode == 0, r.stderr
    freqs = [m["frequency_hz"] for m in json.loads(r.stdout)["modes"]]
    assert any(abs(f / 6.244 - 1) < 0.02 for f in freqs)


def test_identify_cli_errors_are_one_line(tmp_path):
    (tmp_path / "bad.csv").write_text("1,2\n3,x\n")
    for args in (["identify", str(tmp_path / "bad.csv"), "--rate", "50"],
                 ["identify", str(tmp_path / "missing.npy"), "--rate", "50"],
                 ["identify", str(tmp_path / "bad.csv")]):
        r = cli(*args)
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert r.stderr.startswith("bridge-modal: error: ")


def test_hostile_array_files_are_refused_in_one_line_before_any_allocation(tmp_path):
    # A 208-byte .npy whose header claims 10¹² samples, a complex .npy, an empty .csv.
    big = tmp_path / "big.npy"
    with open(big, "wb") as fh:
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (10 ** 12, 1)})
        fh.write(b"\0" * 80)
    np.save(tmp_path / "c.npy", np.ones((300, 2)) + 1j)
    (tmp_path / "e.csv").write_text("")
    for name, words in (("big.npy", "header claims more data"), ("c.npy", "complex"),
                        ("e.csv", "no rows")):
        r = cli("identify", str(tmp_path / name), "--rate", "50")
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert words in r.stderr and "Warning" not in r.stderr


def test_model_guided_tracking_uses_shapes_and_flags_a_split_mode():
    from bridge_modal.oma.tracking import match_modes
    shapes = np.array([[1.0, 1.0], [1.0, -1.0], [0.5, 0.0]])          # (sensors, 2 modes)
    mk = lambda f, s: oma.IdentifiedMode(f, 0.01, 0.001, 0.0, 1.0, tuple(s), 10)  # noqa: E731
    # Mode 1 predicted at 4.0 Hz: a pole at 4.05 with the wrong shape, one at 4.1 with its
    # shape. Mode 2 at 6.0: two poles carrying its shape (a vehicle split it).
    ident = [mk(4.05, [1.0, -1.0, 0.0]), mk(4.1, [1.0, 0.95, 0.5]),
             mk(5.9, [1.0, -1.0, 0.05]), mk(6.2, [0.9, -1.0, 0.0])]
    m1, m2 = match_modes(ident, [4.0, 6.0], shapes)
    assert (m1.index, m1.split) == (1, False) and m1.mac > 0.99
    assert m2.split and m2.index == 2                                  # nearest of the two
    none = match_modes(ident, [9.0], shapes[:, :1])[0]
    assert none.index == -1 and math.isnan(none.frequency_hz)
