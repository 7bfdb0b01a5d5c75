"""Traffic-aware identification: the samples when the deck is empty (oma/quiet.py), known
from the traffic layouts (monitoring.DeckOccupancy), identify the bare bridge under flowing
traffic; the oracle is the exact solver's bare frequencies."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest

from bridge_modal import oma, solve, twin
from bridge_modal.core.model import Scenario
from bridge_modal.monitoring.identifier import DeckOccupancy, quiet_enough_s
from bridge_modal.oma.quiet import quiet_samples, runs
from conftest import ROOT


def test_quiet_samples_keep_long_empty_runs_only():
    occupied = np.array([1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0], bool)
    keep = quiet_samples(occupied, 1.0, min_run_s=3.0)
    assert keep.astype(int).tolist() == [0, 1, 1, 1, 0, 1, 1, 1, 1, 1, 0, 0]
    assert runs(keep) == 2 and runs(np.zeros(4, bool)) == 0


def test_occupancy_between_layouts_is_conservative_and_unknown_outside_them():
    d = DeckOccupancy()
    for k, on in enumerate([False, True, False, False]):
        d.add(k * 1_000_000_000, on)
    # Samples at 0, 0.5, …, 2.5 s: occupied while either neighbouring layout had a vehicle on.
    assert d.mask(0, 2.0, 6).astype(int).tolist() == [1, 1, 1, 1, 0, 0]
    assert d.mask(-1, 2.0, 4) is None                   # before the first layout: not known
    assert d.mask(2_500_000_000, 2.0, 4) is None         # beyond the last one
    d.add(500_000_000, True)                            # out of order: ignored
    assert d.mask(2_000_000_000, 2.0, 3).astype(int).tolist() == [0, 0, 0]


def test_the_empty_deck_identifies_the_bare_bridge_under_flowing_traffic():
    # Ten minutes of flowing traffic with trucks on the three-span twin; the deck's empty
    # stretches (from 10 Hz layouts, as a bag carries them) against the exact bare solve.
    run = twin.load_run(dict(
        bridge=dict(spans=[25.0, 30.0, 25.0], flexural_rigidity=7.9586e10,
                    mass_per_length=2.0e4),
        vehicle_classes=str(ROOT / "config" / "vehicle_classes.yaml"),
        traffic=dict(vehicles_per_minute=5, classes=dict(car=0.5, van=0.2, anchor_truck=0.2,
                                                         paper_truck=0.1),
                     speed_m_s=[12.0, 25.0]),
        sensors=[dict(name=f"a{i}", x=x) for i, x in enumerate([12.5, 33.0, 47.0, 67.5])],
        duration_s=600.0, sample_rate_hz=50.0, damping_ratio=0.015, roughness="B",
        ambient="default", seed=5, noise={"acceleration_m_s2_per_sqrt_hz": 2e-5}))
    resp = twin.simulate(run)
    wb = np.array([v.vehicle.wheelbase for v in resp.vehicles])
    occ = DeckOccupancy()
    t = np.arange(0.0, 600.0 + 1e-9, 0.1)
    x = resp.vehicle_x_m(t)
    for i, ti in enumerate(t):
        occ.add(int(round(ti * 1e9)), bool(((x[i] + wb >= 0) & (x[i] <= 80.0)).any()))
    a = resp.acceleration_m_s2
    keep = quiet_samples(occ.mask(0, 50.0, a.shape[0]), 50.0)
    assert keep.sum() / 50.0 >= quiet_enough_s(600.0)
    modes = oma.identify(a, 50.0, use=keep, f_min_hz=2.0, f_max_hz=20.0)
    bare = solve(Scenario(run.bridge), modes=4).frequencies_hz
    for f in bare:
        got = min((m.frequency_hz for m in modes), key=lambda g: abs(g - f))
        assert abs(got / f - 1) < 0.002, (f, got)         # the study: spread ≤ 0.05 %


def test_correlations_with_gaps_take_each_lag_from_pairs_truly_that_far_apart():
    # The oracle: the products summed by hand over the pairs whose two samples are both used
    # (within one run, or across a gap at the true time lag, never as the false neighbours
    # that joining the runs end to end would make).
    rng = np.random.default_rng(3)
    y = rng.standard_normal((40, 2))
    use = np.zeros(40, bool)
    use[2:12] = use[15:19] = use[25:38] = True
    R = oma.ssi.correlations(y, 6, use)
    for k in range(7):
        pairs = [t for t in range(40 - k) if use[t] and use[t + k]]
        want = sum(np.outer(y[t + k], y[t]) for t in pairs) / len(pairs)
        assert np.allclose(R[k], want, rtol=1e-10, atol=1e-12), k
    # All used: the plain unbiased correlations.
    assert np.allclose(oma.ssi.correlations(y, 6, np.ones(40, bool)),
                       oma.ssi.correlations(y, 6), rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError, match="5 lags apart"):
        oma.ssi.correlations(y, 6, np.arange(40) < 5)     # no pair of used samples 5 apart


def test_a_fresh_bridge_with_a_low_first_mode_is_found_from_its_empty_deck():
    # Unseen bridge 402 (two spans, lowest mode 1.36 Hz): with its empty-deck runs joined end
    # to end mode 1 was lost; kept apart, every visible mode is found near the exact bare one.
    from bridge_modal.twin import unseen
    run = twin.load_run(unseen.unseen_run(402, "flow", str(ROOT / "config" /
                                                           "vehicle_classes.yaml")))
    resp = twin.simulate(run)
    truth = unseen.truth(run)
    wb = np.array([v.vehicle.wheelbase for v in resp.vehicles])
    occ = DeckOccupancy()
    t = np.arange(0.0, run.duration_s + 1e-9, 0.1)
    x = resp.vehicle_x_m(t)
    for i, ti in enumerate(t):
        occ.add(int(round(ti * 1e9)), bool(((x[i] + wb >= 0) &
                                            (x[i] <= run.deck_length_m)).any()))
    a, fs = resp.acceleration_m_s2, run.sample_rate_hz
    keep = quiet_samples(occ.mask(0, fs, a.shape[0]), fs)
    modes = oma.identify(a, fs, use=keep, guide=oma.Guide(truth.bare_hz, truth.shapes))
    assert len(truth.bare_hz) == 5 and truth.bare_hz[0] < 1.5
    for k, f in enumerate(truth.bare_hz):
        got = [m.frequency_hz for m in modes if m.bare_mode == truth.modes[k]]
        assert got and abs(got[0] / f - 1) < 0.006, (f, got)   # the study: ≤ 0.3 %


@pytest.mark.parametrize("whole", [False, True], ids=["traffic-aware", "whole windows"])
def test_monitor_says_which_segments_it_used(tmp_path, whole):
    out = tmp_path / "o"
    cli = [sys.executable, "-m", "bridge_modal.cli", "monitor",
           str(ROOT / "bags" / "4_twin_healthy_three_span.mcap"), "--config",
           str(ROOT / "config" / "twin_identifier.yaml"), "--out", str(out)]
    r = subprocess.run(cli + (["--whole-windows"] if whole else []), capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((out / "windows.csv").open()))
    segments = {row["segments"] for row in rows}
    line = [x for x in r.stdout.splitlines() if x.startswith("where and how much")]
    assert len(line) == 1, r.stdout
    if whole:
        assert segments == {""}
        # Shapes identified with vehicles on the deck are not the bare bridge's: not used.
        assert "shapes: none yet" in line[0]
    else:
        # The empty deck's shapes join the frequencies at the recording's own sensors.
        assert "shapes: at sensors 12.5,33,47,67.5 m, against the model" in line[0], line[0]
        assert all(s.startswith("empty deck: ") for s in segments), segments
        # Every mode found in every window: the empty deck is the bare bridge, which the
        # model guides to (found counts from the same rows).
        found = sum(1 for row in rows if row["identified_hz"])
        assert found == len(rows)


def test_identifier_node_hears_the_traffic_and_says_which_segments_it_used():
    # Over DDS: a model-guided identifier (a 5 m deck) with traffic positions beside the
    # accelerations. Window 1: the deck empty throughout; window 2: a vehicle on it
    # throughout. The window status says which samples were identified.
    import os
    import time
    rclpy = pytest.importorskip("rclpy")
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import Imu, JointState
    from bridge_modal.oma.windowing import NS
    from bridge_modal.ros.identifier import ModalIdentifier
    from test_identifier import chain_samples
    domain = int(os.environ.get("ROS_DOMAIN_ID", "42"))
    acc, _ = chain_samples()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = ModalIdentifier(context=ctx, parameter_overrides=[
        Parameter("sensors", value=["a", "b", "c"]),
        Parameter("sensor_positions_m", value=[1.0, 2.0, 3.0]),
        Parameter("sample_rate_hz", value=100.0), Parameter("window_s", value=20.0),
        Parameter("window_overlap", value=0.0), Parameter("f_min_hz", value=2.0),
        Parameter("f_max_hz", value=40.0), Parameter("bridge.spans", value=[5.0]),
        Parameter("bridge.flexural_rigidity", value=[1e7]),
        Parameter("bridge.mass_per_length", value=[100.0]), Parameter("modes", value=2),
        Parameter("traffic_aware", value=True)])
    tester = rclpy.create_node("traffic_aware_tester", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(tester)
    got: list = []
    tester.create_subscription(DiagnosticArray, "modal/identified_modes", got.append, 10)
    pubs = [tester.create_publisher(Imu, f"sensors/{s}/imu", 100) for s in "abc"]
    pos = tester.create_publisher(JointState, "traffic/vehicle_positions", 10)
    try:
        deadline = time.monotonic() + 20
        while (any(p.get_subscription_count() == 0 for p in pubs + [pos])
               and time.monotonic() < deadline):
            ex.spin_once(timeout_sec=0.05)
        t0 = 1_780_300_800 * NS
        # Best effort: the first layouts can be lost while discovery completes; send an
        # empty one until the node has it.
        deadline = time.monotonic() + 20
        while not node._occupancy._t and time.monotonic() < deadline:
            js = JointState()
            js.header.stamp.sec, js.header.stamp.nanosec = divmod(t0 - NS, NS)
            pos.publish(js)
            for _ in range(10):
                ex.spin_once(timeout_sec=0.01)
        assert node._occupancy._t
        for k in range(4200):
            t = t0 + k * NS // 100
            if k % 10 == 0:                        # layouts at 10 Hz, as a traffic system
                js = JointState(name=["v"] if k >= 2000 else [],
                                position=[2.0] if k >= 2000 else [])
                js.header.stamp.sec, js.header.stamp.nanosec = divmod(t, NS)
                pos.publish(js)
            for j, p in enumerate(pubs):
                msg = Imu()
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, NS)
                msg.linear_acceleration.z = float(acc[k, j]) + 9.80665
                p.publish(msg)
            if k % 20 == 19:
                for _ in range(80):
                    ex.spin_once(timeout_sec=0.0)
        deadline = time.monotonic() + 60
        while len(got) < 2 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        segs = [{kv.key: kv.value for kv in m.status[0].values}.get("segments") for m in got]
        assert len(segs) >= 2, segs
        assert segs[0].startswith("empty deck: 20 s of 20 s in 1 segment"), segs[0]
        assert segs[1].startswith("whole window (the deck was empty 0 s"), segs[1]
    finally:
        ex.shutdown()
        node.destroy_node()
        tester.destroy_node()
        ctx.try_shutdown()
