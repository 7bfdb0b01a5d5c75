"""Replaying bags: offline (deterministic, CSV + MCAP + PNG, CLI) and onto the ROS graph into
the real node, whose predictions must equal the offline ones for the same layouts."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bridge_modal.cli import main
from bridge_modal.io.bag import read_bag
from bridge_modal.workflows.node_config import load_monitor_settings
from bridge_modal.monitoring import Predictor, TrafficState
from bridge_modal.replay import replay
from conftest import BAG_CONFIGS, ROOT, ros_tester

DOMAIN = int(os.environ.get("ROS_DOMAIN_ID", "42"))
BIN = Path(sys.executable).parent
BAG1 = ROOT / "bags" / "1_truck_two_span.mcap"


def test_offline_replay_twice_is_identical(tmp_path, offline_replays):
    settings = load_monitor_settings(ROOT / "config" / "three_span_paper.yaml")
    bag = "3_mixed_three_span_damaged.mcap"
    again = replay(ROOT / "bags" / bag, settings)
    assert again.predictions == offline_replays[bag].predictions
    assert again.rows == offline_replays[bag].rows
    # The files too, byte for byte (no wall clock anywhere in them).
    for run in ("a", "b"):
        assert main(["replay", str(BAG1), "--config",
                     str(ROOT / "config" / "two_span_paper.yaml"),
                     "--out", str(tmp_path / run)]) == 0
    for name in ("predictions.csv", "outputs.mcap"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_offline_replay_cli_writes_csv_mcap_and_png(tmp_path, capsys):
    pytest.importorskip("rclpy")
    import readers
    out = tmp_path / "r"
    assert main(["replay", str(BAG1), "--config", str(ROOT / "config" / "two_span_paper.yaml"),
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "levels reached" in text and "layouts solved" in text
    rows = list(csv.DictReader(open(out / "predictions.csv")))
    assert rows and {"t_s", "event", "predicted_hz_1", "compensated_hz_3"} <= set(rows[0])
    png = (out / "plot.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    got = readers.all_readers(out / "outputs.mcap")
    assert got["rosbags"] == got["mcap_ros2"] == got["rclpy"]
    solves = [r for r in rows if r["event"] == "solve"]
    published = np.array([m["data"] for m in got["rosbags"]["/modal/predicted_frequencies"]])
    in_csv = np.array([[float(r[f"predicted_hz_{i}"]) for i in (1, 2, 3)] for r in solves])
    assert published.shape == in_csv.shape and np.allclose(published, in_csv, rtol=1e-9)
    # The truck raises the first frequency of the two-span bridge (its own is far below).
    f1 = np.array([float(r["predicted_hz_1"]) for r in solves])
    assert f1.max() > f1[0] * 1.01


@pytest.mark.parametrize("args, needle", [
    (["replay", str(BAG1)], "--config is required"),
    (["replay", "missing.mcap", "--config", "config/two_span_paper.yaml"], "no such file"),
    (["replay", str(BAG1), "--config", "missing.yaml"], "missing.yaml"),
    (["report", str(BAG1)], "holds no mode statuses"),
])
def test_replay_errors_are_one_line(args, needle, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def layouts_by_stamp(bag: Path, settings, stamps: set[float]) -> dict:
    """The scenario of each layout of ``bag`` whose stamp is in ``stamps``."""
    traffic = TrafficState(settings.bridge, settings.classes, settings.default_vehicle_class,
                           settings.position_tolerance_m)
    out = {}
    for m in read_bag(bag):
        if m.topic.endswith("vehicle_parameters"):
            for st in m.message.status:
                traffic.update_parameters(st.name, {kv.key: kv.value for kv in st.values})
        elif m.topic.endswith("vehicle_positions"):
            s = m.message.header.stamp.sec + m.message.header.stamp.nanosec * 1e-9
            if s in stamps:
                out[s] = traffic.scenario(list(m.message.name), list(m.message.position))
    return out


@pytest.mark.parametrize("bag, rate", [("1_truck_two_span.mcap", 1.0),
                                       ("2_mixed_three_span.mcap", 12.0),
                                       ("3_mixed_three_span_damaged.mcap", 12.0)])
def test_live_node_on_a_bag_predicts_what_the_offline_replay_does(bag, rate, tmp_path,
                                                                  offline_replays):
    pytest.importorskip("rclpy")
    from bridge_modal.ros.player import Player
    config = ROOT / "config" / BAG_CONFIGS[bag]
    record = tmp_path / "live.mcap"
    proc = subprocess.Popen([str(BIN / "modal_monitor"), "--ros-args", "--params-file",
                             str(config), "-p", f"record_path:={record}",
                             "-p", "max_solve_rate_hz:=500.0"],
                            cwd=ROOT, env=dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN)),
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        with ros_tester("bag_player", DOMAIN) as (node, _ex):
            player = Player(node, str(ROOT / "bags" / bag))
            assert player.wait_for_subscribers(30), proc.stderr.read() if proc.poll() else ""
            time.sleep(0.5)                    # the recorder's subscriptions match too
            assert player.play(rate=rate) == len(player.messages)
            time.sleep(1.5)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0, proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()

    live = {}
    for m in read_bag(record):
        if m.topic == "/diagnostics":
            modes = [st for st in m.message.status if ": mode " in st.name]
            if modes:
                solver = next(st for st in m.message.status if st.name.endswith(": solver"))
                s = float({kv.key: kv.value for kv in solver.values}["layout_stamp_s"])
                live[round(s, 6)] = [float({kv.key: kv.value for kv in st.values}
                                           ["predicted_hz"]) for st in modes]
    offline = {round(s, 6): p for s, p in offline_replays[bag].predictions}
    # How many layouts the live node gets to solve at 12× depends on the machine's load; that
    # every one it solved equals the offline replay does not.
    assert len(live) >= min(10, len(offline))
    missing = {s for s in live if s not in offline}
    settings = load_monitor_settings(config)
    # A layout the live node solved but the offline replay skipped (it moved less than the
    # tolerance since the layout the replay solved last): solve it on its own.
    extra = {}
    if missing:
        predictor = Predictor(settings.bridge, settings.modes)
        scen = layouts_by_stamp(ROOT / "bags" / bag, settings, missing)
        extra = {round(s, 6): predictor.predict(sc)[0] for s, sc in scen.items()}
    for s, got in live.items():
        want = offline.get(s, extra.get(s))
        assert want is not None, s
        assert np.allclose(got, want, rtol=2e-9), (s, got, want)


def test_publish_plays_with_original_timing_and_clock():
    rclpy = pytest.importorskip("rclpy")
    import threading

    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from bridge_modal.ros.player import Player
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    node = rclpy.create_node("clock_player", context=ctx)
    listener = rclpy.create_node("clock_listener", context=ctx)
    clock, layouts = [], []
    listener.create_subscription(Clock, "/clock", lambda m: clock.append(
        m.clock.sec * 10**9 + m.clock.nanosec), 100)
    listener.create_subscription(JointState, "/traffic/vehicle_positions", lambda m: layouts.append(
        (time.monotonic(), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)), 200)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(listener)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.01)
    spinning = threading.Thread(target=spin, daemon=True)
    spinning.start()
    try:
        player = Player(node, str(BAG1), topics=["/traffic/vehicle_positions"], clock=True)
        assert player.wait_for_subscribers(10)
        time.sleep(0.3)
        assert player.play(rate=4.0) == len(player.messages) == 121
        time.sleep(0.3)
    finally:
        stop.set()
        spinning.join(timeout=5)
        ex.shutdown()
        node.destroy_node()
        listener.destroy_node()
        ctx.try_shutdown()
    assert len(layouts) == 121
    wall = np.array([w for w, _ in layouts])
    bag = np.array([b for _, b in layouts]) * 1e-9
    # 6 s of bag at 4× in about 1.5 s of wall time, evenly. The arrival times are the
    # listener thread's, in the same process as the player: on a loaded machine a few can be
    # late and then bunch, so the pacing is judged on the whole run and on most intervals.
    err = np.abs(np.diff(wall) - np.diff(bag) / 4.0)
    assert abs((wall[-1] - wall[0]) - (bag[-1] - bag[0]) / 4.0) < 0.1
    assert np.median(err) < 0.005 and np.mean(err < 0.02) >= 0.9
    assert clock == sorted(clock) and clock[0] >= layouts[0][1] - 10**8
    assert len(clock) >= 121 and clock[-1] == layouts[-1][1]


def test_replay_publish_command_plays_every_topic():
    pytest.importorskip("rclpy")
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    stamps, params, measured = [], [], []
    with ros_tester("publish_listener", DOMAIN) as (node, ex):
        node.create_subscription(JointState, "/traffic/vehicle_positions", lambda m: stamps.append(
            m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), 200)
        node.create_subscription(DiagnosticArray, "/traffic/vehicle_parameters", params.append,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        node.create_subscription(Float64MultiArray, "/modal/measured_frequencies",
                                 measured.append, 50)
        proc = subprocess.Popen([str(BIN / "bridge-modal"), "replay", str(BAG1), "--publish",
                                 "--rate", "10", "--wait-subscribers", "20"],
                                cwd=ROOT, env=dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN)),
                                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.02)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "published 135 messages" in out
    bag = [m.message.header.stamp.sec * 10**9 + m.message.header.stamp.nanosec
           for m in read_bag(BAG1) if m.topic == "/traffic/vehicle_positions"]
    # Volatile topics can lose the first messages while discovery completes on the far side.
    assert stamps == bag[-len(stamps):] and len(stamps) >= 0.9 * len(bag)
    assert len(params) == 1 and params[0].status[0].name == "truck-1"
    assert len(measured) >= 0.9 * 13


def test_replay_publish_stops_at_once_on_sigterm_across_a_gap_and_plays_a_damaged_bag(tmp_path):
    # Two messages ten minutes apart: a SIGTERM in the gap ends the play at once, exit 0, no
    # traceback. The bag is then damaged in its first chunk: played with a warning, not refused.
    pytest.importorskip("rclpy")
    import signal
    from bridge_modal.io.bag import BagWriter, QoS
    path = tmp_path / "gap.mcap"
    with BagWriter(path) as w:
        w.add_topic("/traffic/vehicle_positions", "sensor_msgs/msg/JointState", QoS())
        for t in (1, 601):
            w.write("/traffic/vehicle_positions", {
                "header": {"stamp": {"sec": t, "nanosec": 0}, "frame_id": ""},
                "name": [], "position": [], "velocity": [], "effort": []}, t * 10**9)
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN))
    proc = subprocess.Popen([str(BIN / "bridge-modal"), "replay", str(path), "--publish"],
                            cwd=ROOT, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=15)
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "published 1 messages" in out and "stopped" in out
    from mcap.reader import make_reader
    from test_data_safety import chunked_copy
    damaged = tmp_path / "damaged.mcap"
    chunked_copy(BAG1, damaged, 20)
    with open(damaged, "rb") as f:
        hit = make_reader(f).get_summary().chunk_indexes[1]
    data = bytearray(damaged.read_bytes())
    middle = hit.chunk_start_offset + hit.chunk_length // 2
    for k in range(middle, middle + 64):
        data[k] ^= 0x5A
    damaged.write_bytes(bytes(data))
    r = subprocess.run([str(BIN / "bridge-modal"), "replay", str(damaged), "--publish",
                        "--rate", "50"], cwd=ROOT, env=env, stdin=subprocess.DEVNULL,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "skipped" in r.stderr and "published" in r.stdout
