"""The identifier: windows from sensor streams (pure), and the node over real rclpy and Fast
DDS, publishing measured frequencies and its stamped output, naming a bad sensor."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from bridge_modal.io.identified import parse_identified
from bridge_modal.oma.windowing import NS, WindowAssembler
from conftest import ROOT

DOMAIN = int(os.environ.get("ROS_DOMAIN_ID", "42"))


def feed(asm, names, fs, n, start_ns=10**18, skip=None, nan_at=None, rate=None):
    rng = np.random.default_rng(0)
    for k in range(n):
        for j, s in enumerate(names):
            if skip and (s, k) in skip:
                continue
            r = rate.get(s, fs) if rate else fs
            v = float(rng.standard_normal())
            if nan_at and nan_at == (s, k):
                v = float("nan")
            asm.add(s, start_ns + int(round(k * NS / r)), v)


def test_windows_follow_the_schedule_and_hold_the_grid():
    asm = WindowAssembler(["a", "b"], 50.0, window_s=10.0, step_s=5.0)
    feed(asm, ["a", "b"], 50.0, 50 * 21)
    ws = asm.ready()
    assert [(w.end_ns - 10**18) / NS for w in ws] == [10.0, 15.0, 20.0]
    assert all(w.acc.shape == (500, 2) and w.sensors == ("a", "b") and not w.problems
               for w in ws)
    assert asm.ready() == []
    # Bounded: a buffer never holds more than 1.5 × (window + step) of samples.
    feed(asm, ["a", "b"], 50.0, 50 * 200, start_ns=10**18 + 21 * NS)
    assert len(asm._t["a"]) <= 1.5 * 15 * 50 + 16


def test_a_bad_sensor_is_left_out_and_named():
    names = ["good", "gappy", "nan", "fast"]
    asm = WindowAssembler(names, 50.0, window_s=10.0, step_s=10.0)
    gaps = {("gappy", k) for k in range(100, 150)}                  # 1 s missing
    feed(asm, names, 50.0, 560, skip=gaps, nan_at=("nan", 20), rate={"fast": 55.0})
    (w,) = asm.ready()
    assert w.sensors == ("good",)
    text = " | ".join(w.problems)
    assert "sensor gappy: gaps" in text and "sensor nan: 1 sample(s) not finite" in text
    assert "sensor fast: sample rate 55 Hz, expected 50 Hz" in text


def test_a_sensor_whose_stamps_go_back_is_named_for_that_not_for_its_rate():
    # Samples in pairs swapped (each second stamp earlier than the one before it): half are
    # dropped as out of order, and the window says so instead of "sample rate 25 Hz".
    asm = WindowAssembler(["good", "shuffled"], 50.0, window_s=10.0, step_s=10.0)
    t0 = 10**18
    for k in range(560):
        asm.add("good", t0 + k * NS // 50, float(np.sin(k / 3.0)))
        j = k + 1 if k % 2 == 0 else k - 1
        asm.add("shuffled", t0 + j * NS // 50, float(np.sin(j / 3.0)))
    (w,) = asm.ready()
    assert w.sensors == ("good",)
    (text,) = w.problems
    assert "sensor shuffled:" in text and "out of order" in text and "dropped" in text


def test_a_silent_sensor_does_not_hold_the_windows_back():
    asm = WindowAssembler(["a", "quiet"], 50.0, window_s=10.0, step_s=10.0, silence_s=5.0)
    feed(asm, ["a"], 50.0, 50 * 14)
    assert asm.ready() == []                                        # waiting for "quiet"
    feed(asm, ["a"], 50.0, 50 * 2, start_ns=10**18 + 14 * NS)
    (w,) = asm.ready()
    assert w.sensors == ("a",) and w.problems == ("sensor quiet: silent (no samples in the "
                                                  "window)",)


rclpy = pytest.importorskip("rclpy")


def chain_samples():
    sys.path.insert(0, str(ROOT / "test"))
    from test_oma import chain_response
    acc, f, _ = chain_response(n_samples=4200, fs=100.0, seed=3)
    return acc, f


def test_identifier_node_publishes_frequencies_and_names_a_silent_sensor():
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64MultiArray

    from bridge_modal.ros.identifier import ModalIdentifier
    acc, f_true = chain_samples()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    node = ModalIdentifier(context=ctx, parameter_overrides=[
        Parameter("sensors", value=["a", "b", "c", "dead"]),
        Parameter("sensor_positions_m", value=[1.0, 2.0, 3.0, 4.0]),
        Parameter("sample_rate_hz", value=100.0), Parameter("window_s", value=40.0),
        Parameter("window_overlap", value=0.0), Parameter("f_min_hz", value=2.0),
        Parameter("f_max_hz", value=40.0), Parameter("silence_timeout_s", value=1.0)])
    tester = rclpy.create_node("identifier_tester", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(tester)
    got_f, got_modes, diags = [], [], []
    tester.create_subscription(Float64MultiArray, "modal/measured_frequencies",
                               lambda m: got_f.append(list(m.data)), 10)
    tester.create_subscription(DiagnosticArray, "modal/identified_modes", got_modes.append, 10)
    tester.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    pubs = [tester.create_publisher(Imu, f"sensors/{s}/imu", 100) for s in "abc"]
    try:
        deadline = time.monotonic() + 20
        while any(p.get_subscription_count() == 0 for p in pubs) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        t0 = 1_780_300_800 * NS
        for k in range(acc.shape[0]):
            for j, p in enumerate(pubs):
                msg = Imu()
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t0 + k * NS // 100, NS)
                msg.linear_acceleration.z = float(acc[k, j]) + 9.80665
                p.publish(msg)
            if k % 20 == 19:                       # let the node take what was sent
                for _ in range(80):
                    ex.spin_once(timeout_sec=0.0)
        deadline = time.monotonic() + 60
        while not (got_modes and got_f) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert got_modes and got_f, "no window identified"
        win = parse_identified(got_modes[0].status)
        assert (win.start_ns, win.end_ns) == (t0, t0 + 40 * NS)
        assert got_modes[0].header.stamp.sec * NS + got_modes[0].header.stamp.nanosec == \
            win.end_ns
        np.testing.assert_allclose(win.frequencies_hz, got_f[0])
        np.testing.assert_allclose(got_f[0], f_true, rtol=0.01)
        window = got_modes[0].status[0]
        assert window.level == b"\x01" and "sensor dead: silent" in window.message
        assert {kv.key: kv.value for kv in window.values}["sensors"] == "a,b,c"
        mode1 = {kv.key: kv.value for kv in got_modes[0].status[1].values}
        assert set(mode1) >= {"frequency_hz", "frequency_std_hz", "damping_ratio", "mpc"}
        # A late joiner gets the latched windows (reliable, transient local).
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        late: list = []
        tester.create_subscription(DiagnosticArray, "modal/identified_modes", late.append,
                                   QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE,
                                              durability=DurabilityPolicy.TRANSIENT_LOCAL))
        deadline = time.monotonic() + 10
        while len(late) < len(got_modes) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert len(late) == len(got_modes)
        assert parse_identified(late[0].status).end_ns == win.end_ns
        def named() -> bool:
            return any("sensor dead: silent" in s.message and s.level == b"\x01"
                       for d in diags for s in d.status)
        deadline = time.monotonic() + 5
        while not named() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert named()
    finally:
        ex.shutdown()
        node.destroy_node()
        tester.destroy_node()
        ctx.try_shutdown()


@pytest.mark.parametrize("override, words", [
    (["-p", "window_overlap:=0.99"], ["window_overlap", "0.99"]),
    (["-p", "sensor_positions_m:=[1.0]", "-p", "sensors:=[a,b]"], ["sensor_positions_m", "2"]),
])
def test_invalid_parameters_exit_1_with_one_line(override, words):
    r = subprocess.run([sys.executable, "-m", "bridge_modal.ros.identifier", "--ros-args",
                        *override], capture_output=True, text=True, timeout=60, cwd=ROOT,
                       env=dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN)))
    assert r.returncode == 1, r.stderr
    line = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(line) == 1 and line[0].startswith("modal_identifier: error: ")
    for w in words:
        assert w in line[0]
