"""The node's recording (``record_path``): a rosbag2-style MCAP read back by three independent
readers, equal to what went over DDS; crash safety under SIGKILL; ``recover``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from mcap.reader import make_reader  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402

import readers  # noqa: E402
from bridge_modal import BridgeModalError  # noqa: E402
from bridge_modal.io.bag import recover  # noqa: E402
from bridge_modal.io.schemas import installed_type_hash  # noqa: E402
from conftest import ROOT, ros_tester  # noqa: E402
from test_node import TRUCK, Harness  # noqa: E402

DOMAIN = int(os.environ.get("ROS_DOMAIN_ID", "42"))
BIN = Path(sys.executable).parent


def test_recording_is_read_back_equal_by_three_readers(tmp_path):
    path = tmp_path / "rec.mcap"
    h = Harness(record_path=str(path))
    sent_layouts = [(["A", "B"], [12.5, 47.5], 12.25), (["A"], [20.0], 13.5),
                    (["A", "B"], [21.0, 60.0], 14.75)]
    try:
        # The recorder's subscriptions too must be matched before the first message.
        assert h.spin_until(lambda: h.pub_pos.get_subscription_count() >= 2
                            and h.pub_meas.get_subscription_count() >= 2, 10)
        h.spin_until(lambda: False, 0.5)     # and the subscribers' side has matched too
        h.send_parameters({"A": TRUCK, "B": {"class": "car"}})
        for i, (names, pos, stamp) in enumerate(sent_layouts):
            h.send_layout(names, pos, stamp=stamp)
            assert h.spin_until(lambda: len(h.predicted) > i, 10)
        h.pub_meas.publish(Float64MultiArray(data=[1.5, 4.1, 6.7]))
        h.pub_meas.publish(Float64MultiArray(data=[]))        # empty trailing sequence
        n_pred = len(h.predicted)
        h.spin_until(lambda: False, 1.0)                       # let the recorder catch up
        received_pred = list(h.predicted)
    finally:
        h.close()
    got = readers.all_readers(path)
    assert got["rosbags"] == got["mcap_ros2"] == got["rclpy"]
    msgs = got["rosbags"]
    assert set(msgs) == {"/traffic/vehicle_positions", "/traffic/vehicle_parameters",
                         "/modal/measured_frequencies", "/modal/predicted_frequencies",
                         "/diagnostics"}
    layouts = [(m["name"], m["position"], m["header"]["stamp"]["sec"]
                + m["header"]["stamp"]["nanosec"] * 1e-9)
               for m in msgs["/traffic/vehicle_positions"]]
    assert layouts == sent_layouts
    assert [m["data"] for m in msgs["/modal/measured_frequencies"]] == [[1.5, 4.1, 6.7], []]
    (params,) = msgs["/traffic/vehicle_parameters"]
    assert [s["name"] for s in params["status"]] == ["A", "B"]
    assert {kv["key"]: float(kv["value"]) for kv in params["status"][0]["values"]} == TRUCK
    assert [m["data"] for m in msgs["/modal/predicted_frequencies"]] == received_pred
    assert len(received_pred) == n_pred >= 3
    assert msgs["/diagnostics"]

    # `bridge-modal report` reads the node's /diagnostics back into a table and a plot.
    from bridge_modal.cli import main
    assert main(["report", str(path), "--png", str(tmp_path / "r.png"),
                 "--csv", str(tmp_path / "r.csv")]) == 0
    assert (tmp_path / "r.png").stat().st_size > 10_000
    assert (tmp_path / "r.csv").read_text().count("\n") == 1 + sum(
        1 for d in msgs["/diagnostics"] if any(": mode " in st["name"] for st in d["status"]))

    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert summary.statistics.message_count == sum(len(v) for v in msgs.values())
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        assert (schema.encoding, ch.message_encoding) == ("ros2msg", "cdr")
        assert ch.metadata["topic_type_hash"] == installed_type_hash(schema.name)
        (qos,) = yaml.safe_load(ch.metadata["offered_qos_profiles"])
        want = "transient_local" if ch.topic.endswith("vehicle_parameters") else "volatile"
        # Sensor data (temperature) is recorded best effort: it hears both kinds of publisher.
        reliability = "best_effort" if ch.topic.endswith("temperature") else "reliable"
        assert (qos["reliability"], qos["durability"]) == (reliability, want)


def test_record_path_cannot_change_at_runtime(tmp_path):
    from rclpy.parameter import Parameter
    h = Harness(record_path=str(tmp_path / "a.mcap"))
    try:
        (res,) = h.node.set_parameters([Parameter("record_path", value=str(tmp_path / "b"))])
        assert not res.successful and "read-only" in res.reason and "record_path" in res.reason
    finally:
        h.close()


def test_unwritable_record_path_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(BridgeModalError, match="record_path: cannot write"):
        Harness(record_path=str(blocker / "x.mcap"))


def _record_then_kill(proc, pub, pub_par, ex, got, sig=signal.SIGKILL) -> list[float]:
    """Wait for the node, probe until it answers, send 40 layouts, wait two flush intervals,
    SIGKILL it; returns the positions sent after the probe."""
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        ex.spin_once(timeout_sec=0.05)
    pub_par.publish(DiagnosticArray(status=[DiagnosticStatus(name="t", values=[
        KeyValue(key="class", value="anchor_truck")])]))
    # Publisher-side matching does not mean the node's side has matched yet: probe until
    # the node answers, so that what follows reaches it (and its recorder).
    end = time.monotonic() + 30
    probe = 0
    while not got and time.monotonic() < end:
        assert proc.poll() is None, proc.stderr.read()
        pub.publish(JointState(name=["t"], position=[70.0 + 0.5 * (probe % 10)]))
        probe += 1
        ex.spin_once(timeout_sec=0.1)
    assert got, "the node never answered"
    # The recorder listens on raw subscriptions of its own, which can match later than the
    # solver's (seen beside two CPU burners: the first layouts after the answer went
    # unrecorded). Go on probing for a second: probes are ≥ 70 m and allowed in the file.
    settle = time.monotonic() + 1.0
    while time.monotonic() < settle:
        pub.publish(JointState(name=["t"], position=[70.0 + 0.5 * (probe % 10)]))
        probe += 1
        ex.spin_once(timeout_sec=0.1)
    sent = []
    for i in range(40):
        x = 1.0 + 1.5 * i
        pub.publish(JointState(name=["t"], position=[x]))
        sent.append(x)
        ex.spin_once(timeout_sec=0.02)
    # Everything above is older than two flush intervals when the node is killed.
    end = time.monotonic() + 1.5
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    proc.send_signal(sig)
    proc.wait(timeout=20)
    return sent


def _record_and_signal(path, sig) -> tuple[list[float], int, str]:
    """A recording modal_monitor: probe, send layouts, then ``sig``; (positions sent, exit
    status, stderr)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN))
    proc = subprocess.Popen([str(BIN / "modal_monitor"), "--ros-args", "--params-file",
                             str(ROOT / "config" / "three_span_paper.yaml"),
                             "-p", f"record_path:={path}"],
                            cwd=ROOT, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        with ros_tester("signal_tester", DOMAIN) as (node, ex):
            pub = node.create_publisher(JointState, "traffic/vehicle_positions", 10)
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
            pub_par = node.create_publisher(DiagnosticArray, "traffic/vehicle_parameters", qos)
            got: list = []
            node.create_subscription(Float64MultiArray, "modal/predicted_frequencies",
                                     got.append, 10)
            sent = _record_then_kill(proc, pub, pub_par, ex, got, sig=sig)
    finally:
        if proc.poll() is None:
            proc.kill()
        err = proc.communicate()[1]
    return sent, proc.returncode, err


def test_sigkill_loses_at_most_the_last_flush_interval(tmp_path):
    path = tmp_path / "killed.mcap"
    sent, _, _ = _record_and_signal(path, signal.SIGKILL)
    # No footer: the indexed reader cannot use the file as it is.
    with open(path, "rb") as f:
        with pytest.raises(Exception):
            list(make_reader(f).iter_messages())
    fixed = tmp_path / "recovered.mcap"
    kept = recover(path, fixed)
    got_back = readers.all_readers(fixed)
    assert got_back["rosbags"] == got_back["mcap_ros2"] == got_back["rclpy"]
    positions = [m["position"][0] for m in got_back["rosbags"]["/traffic/vehicle_positions"]]
    assert positions[-len(sent):] == sent and all(p >= 70.0 for p in positions[:-len(sent)])
    assert got_back["rosbags"]["/modal/predicted_frequencies"]
    assert kept == sum(len(v) for v in got_back["rosbags"].values())


def test_sighup_stops_the_node_cleanly_and_the_recording_keeps_its_footer(tmp_path):
    path = tmp_path / "hup.mcap"
    sent, code, err = _record_and_signal(path, signal.SIGHUP)
    assert code == 0 and "Traceback" not in err, err
    # Closed with summary and footer: the indexed reader reads it as it is.
    with open(path, "rb") as f:
        positions = [m.data for _s, c, m in make_reader(f).iter_messages()
                     if c.topic == "/traffic/vehicle_positions"]
    got_back = readers.all_readers(path)
    assert got_back["rosbags"] == got_back["mcap_ros2"] == got_back["rclpy"]
    xs = [m["position"][0] for m in got_back["rosbags"]["/traffic/vehicle_positions"]]
    assert len(positions) == len(xs) and xs[-len(sent):] == sent


def test_recover_keeps_every_complete_chunk_of_a_cut_file(tmp_path):
    from bridge_modal.cli import main
    from bridge_modal.io.bag import BagWriter
    src = tmp_path / "cut.mcap"
    w = BagWriter(src)
    w.add_topic("/modal/measured_frequencies", "std_msgs/msg/Float64MultiArray")
    sizes = []
    for i in range(100):
        w.write("/modal/measured_frequencies", {"layout": {"dim": [], "data_offset": 0},
                                                "data": [float(i), i + 0.5]}, 10**9 + i)
        if i % 10 == 9:
            w.flush()
            sizes.append(src.stat().st_size)
    # The process "dies" half-way through the last chunk it was writing.
    w._file.close()
    data = src.read_bytes()
    src.write_bytes(data[: (sizes[6] + sizes[7]) // 2])
    assert main(["recover", str(src), str(tmp_path / "ok.mcap")]) == 0
    got = readers.all_readers(tmp_path / "ok.mcap")
    assert got["rosbags"] == got["mcap_ros2"] == got["rclpy"]
    assert [m["data"] for m in got["rosbags"]["/modal/measured_frequencies"]] == \
        [[float(i), i + 0.5] for i in range(70)]


def test_recover_errors(tmp_path):
    from bridge_modal.cli import main
    assert main(["recover", str(tmp_path / "missing.mcap"), str(tmp_path / "o.mcap")]) == 2
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    assert main(["recover", str(junk), str(tmp_path / "o.mcap")]) == 2


def test_a_full_disk_stops_the_recording_not_the_monitoring(tmp_path):
    import numpy as np
    disk = tmp_path / "disk"
    disk.mkdir()
    # A real file system that fills up: a 64 KiB tmpfs (needs root, as on CI).
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")
    try:
        path = disk / "rec.mcap"
        h = Harness(record_path=str(path))
        try:
            assert h.spin_until(lambda: h.pub_pos.get_subscription_count() >= 2, 10)
            h.spin_until(lambda: False, 0.5)
            h.send_parameters({"A": TRUCK})
            h.send_layout(["A"], [12.5], stamp=1.0)
            assert h.spin_until(lambda: len(h.predicted) >= 1, 10)
            # Incompressible layouts until the disk is full (unknown ids: the node drops them
            # with a WARN, the recorder still records them).
            rng = np.random.default_rng(0)
            for k in range(400):
                h.send_layout([f"x{rng.integers(1 << 60)}" for _ in range(60)],
                              rng.uniform(0, 100, 60).tolist(), stamp=2.0 + k * 0.01)
                h.spin_until(lambda: False, 0.01)
                if h.node._recorder.failed:
                    break
            assert h.spin_until(lambda: bool(h.node._recorder.failed), 10)
            assert "No space left on device" in h.node._recorder.failed
            # Monitoring goes on: a new layout is still solved and published …
            n = len(h.predicted)
            h.send_layout(["A"], [40.0], stamp=20.0)
            assert h.spin_until(lambda: len(h.predicted) > n, 10)
            # … and the solver status says ERROR, naming the recording.
            def reported():
                for d in h.diagnostics:
                    for st in d.status:
                        if st.name.endswith(": solver") and st.level == b"\x02" and \
                                "recording to" in {kv.key: kv.value for kv in
                                                   st.values}["last_problem"]:
                            return True
                return False
            assert h.spin_until(reported, 10)
        finally:
            h.close()
        # What was flushed before the failure is readable.
        kept = recover(path, tmp_path / "kept.mcap")
        got = readers.with_rosbags(tmp_path / "kept.mcap")
        assert kept >= 2 and got["/traffic/vehicle_positions"][0]["position"] == [12.5]
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)
