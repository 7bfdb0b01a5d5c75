"""``bridge-modal stack``: the identifier and the monitor as one supervised group over real
DDS — both nodes up in their namespace, a signal stops both cleanly (the recording closed with
its footer), a child's death is reported and stops the rest."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from conftest import ROOT  # noqa: E402
from readers import with_rosbags  # noqa: E402

DOMAIN = int(os.environ.get("ROS_DOMAIN_ID", "42"))
CONFIGS = [str(ROOT / "config" / "twin_identifier.yaml"),
           str(ROOT / "config" / "three_span_paper.yaml")]


@pytest.fixture(autouse=True)
def no_stack_left():
    """Kill any stack a failed test left running."""
    yield
    for p in STARTED:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


STARTED: list[subprocess.Popen] = []


def start(tmp_path, *extra):
    proc = subprocess.Popen([sys.executable, "-m", "bridge_modal", "stack", *CONFIGS, *extra],
                            cwd=tmp_path, env=dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN)),
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    STARTED.append(proc)
    pids = {}
    while len(pids) < 2:
        line = proc.stderr.readline()
        assert line, "the stack ended before starting both nodes"
        if line.startswith("bridge-modal stack: started"):
            name, pid = line.split("started ")[1].split(" (pid ")
            pids[name] = int(pid.rstrip(")\n"))
    return proc, pids


class StackTester:
    def __init__(self, ns: str):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN)
        self.node = rclpy.create_node("stack_tester", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.got: list[list[float]] = []
        pre = f"/{ns}" if ns else ""
        self.node.create_subscription(Float64MultiArray, f"{pre}/modal/predicted_frequencies",
                                      lambda m: self.got.append(list(m.data)), 10)
        self.pub = self.node.create_publisher(JointState, f"{pre}/traffic/vehicle_positions",
                                              10)

    def spin_until(self, cond, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            self.ex.spin_once(timeout_sec=0.05)
        return cond()

    def nodes(self) -> set[str]:
        return {f"{ns.rstrip('/')}/{n}" for n, ns in self.node.get_node_names_and_namespaces()}

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def test_the_stack_runs_both_nodes_in_a_namespace_and_stops_them_cleanly(tmp_path):
    record = tmp_path / "stack.mcap"
    proc, pids = start(tmp_path, "--namespace", "bridge_a", "--record", str(record))
    t = StackTester("bridge_a")
    try:
        want = {"/bridge_a/bridge_modal_monitor", "/bridge_a/bridge_modal_identifier"}
        assert t.spin_until(lambda: want <= t.nodes(), 30), t.nodes()
        assert t.spin_until(lambda: t.pub.get_subscription_count() >= 1 and
                            t.node.count_publishers("/bridge_a/modal/predicted_frequencies")
                            >= 1, 20)
        # A car (the config's default class) moving along: each layout is new, so one that
        # discovery still loses (best effort, a busy machine) is followed by another.
        x = 1.0
        while not t.got and x < 70.0:
            t.pub.publish(JointState(name=["car"], position=[x]))
            t.spin_until(lambda: bool(t.got), 1.0)
            x += 1.0
        assert t.got
        assert len(t.got[-1]) == 5
    finally:
        t.close()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=40)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    for pid in pids.values():                         # both children are gone
        assert not os.path.exists(f"/proc/{pid}") or \
            open(f"/proc/{pid}/stat").read().split()[2] == "Z"
    topics = with_rosbags(record)                     # closed with its footer
    assert topics["/bridge_a/traffic/vehicle_positions"]


def test_a_child_that_dies_is_reported_and_stops_the_rest(tmp_path):
    record = tmp_path / "stack.mcap"
    proc, pids = start(tmp_path, "--record", str(record))
    t = StackTester("")
    try:
        assert t.spin_until(lambda: "/bridge_modal_monitor" in t.nodes(), 30)
    finally:
        t.close()
    os.kill(pids["modal_identifier"], signal.SIGKILL)
    out, err = proc.communicate(timeout=40)
    assert proc.returncode == 1
    assert "modal_identifier exited with status -9; stopping the others" in err
    assert "Traceback" not in err
    with_rosbags(record)                              # the monitor closed it with its footer


def test_bad_stack_input_is_one_line(tmp_path):
    for args, words in ((["nope.yaml"], "no such file"),
                        ([CONFIGS[0]], "no params file holds the monitor's parameters"),
                        ([CONFIGS[1], "--namespace", "a b"], "--namespace")):
        r = subprocess.run([sys.executable, "-m", "bridge_modal", "stack", *args], cwd=tmp_path,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert words in r.stderr
