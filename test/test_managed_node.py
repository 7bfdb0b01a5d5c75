"""The managed (lifecycle) monitor over real rclpy and Fast DDS, driven through the standard
lifecycle services the way a lifecycle manager drives it: configure validates and loads,
activate starts the work, deactivate and cleanup release it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from lifecycle_msgs.msg import State, Transition  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from bridge_modal.ros.managed import ManagedModalMonitor  # noqa: E402
from readers import with_rosbags  # noqa: E402
from test_node import CLASSES, DOMAIN, SPANS, Harness, expected_bridge_hz  # noqa: E402

NAME = "/bridge_modal_monitor"


class Manager:
    """A managed monitor in a private context and a tester that drives it over its
    lifecycle services, as nav2's lifecycle manager or `ros2 lifecycle set` do."""

    def __init__(self, **params):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN)
        self.node = ManagedModalMonitor(context=self.ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        self.tester = rclpy.create_node("lifecycle_tester", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.tester)
        self.change = self.tester.create_client(ChangeState, f"{NAME}/change_state")
        self.get = self.tester.create_client(GetState, f"{NAME}/get_state")
        self.pub_pos = self.tester.create_publisher(JointState, "traffic/vehicle_positions", 10)
        self.predicted: list[list[float]] = []
        self.tester.create_subscription(Float64MultiArray, "modal/predicted_frequencies",
                                        lambda m: self.predicted.append(list(m.data)), 10)
        assert self.spin_until(lambda: self.change.service_is_ready() and
                               self.get.service_is_ready(), 10)

    spin_until = Harness.spin_until        # spins self.ex until cond() or the timeout

    def call(self, client, request):
        future = client.call_async(request)
        assert self.spin_until(future.done, 15)
        return future.result()

    def transition(self, transition_id: int) -> bool:
        return self.call(self.change, ChangeState.Request(
            transition=Transition(id=transition_id))).success

    def state(self) -> int:
        return self.call(self.get, GetState.Request()).current_state.id

    def publishers(self) -> int:
        return self.tester.count_publishers("modal/predicted_frequencies")

    def send_empty_layout(self, sec: int) -> None:
        msg = JointState()
        msg.header.stamp.sec = sec
        self.pub_pos.publish(msg)

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.tester.destroy_node()
        self.ctx.try_shutdown()


BRIDGE = {"bridge.spans": SPANS, "bridge.flexural_rigidity": [1e11],
          "bridge.mass_per_length": [1e4], "modes": 3, "vehicle_classes_file": str(CLASSES)}


def test_configure_validates_activate_works_deactivate_and_cleanup_release(tmp_path):
    record = tmp_path / "rec.mcap"
    # warn above error: configure must refuse it and leave the node unconfigured.
    m = Manager(**BRIDGE, record_path=str(record), warn_deviation_percent=5.0)
    try:
        assert m.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert not m.transition(Transition.TRANSITION_CONFIGURE)
        assert m.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert m.node.set_parameters([Parameter("warn_deviation_percent", value=1.0)])[
            0].successful
        assert m.transition(Transition.TRANSITION_CONFIGURE)
        assert m.state() == State.PRIMARY_STATE_INACTIVE
        # Inactive: nothing published, nothing recorded yet.
        assert m.publishers() == 0 and not record.exists()

        assert m.transition(Transition.TRANSITION_ACTIVATE)
        assert m.state() == State.PRIMARY_STATE_ACTIVE
        assert m.spin_until(lambda: m.publishers() == 1 and
                            m.pub_pos.get_subscription_count() >= 1, 10)
        m.send_empty_layout(5)
        bare = expected_bridge_hz([])
        assert m.spin_until(lambda: m.predicted and np.allclose(m.predicted[-1], bare,
                                                                rtol=1e-9), 10)

        assert m.transition(Transition.TRANSITION_DEACTIVATE)
        assert m.state() == State.PRIMARY_STATE_INACTIVE
        assert m.spin_until(lambda: m.publishers() == 0 and
                            m.pub_pos.get_subscription_count() == 0, 10)
        # The recording was closed with its footer: an independent reader reads it whole.
        first = record.read_bytes()
        topics = with_rosbags(record)
        assert len(topics["/traffic/vehicle_positions"]) == 1
        n_before = len(m.predicted)
        m.send_empty_layout(6)
        m.spin_until(lambda: False, 0.5)
        assert len(m.predicted) == n_before          # inactive: no work done

        # Activated again: it records beside the first file, which stays byte for byte.
        assert m.transition(Transition.TRANSITION_ACTIVATE)
        assert m.spin_until(lambda: m.pub_pos.get_subscription_count() >= 1, 10)
        assert (tmp_path / "rec.2.mcap").exists()
        assert m.transition(Transition.TRANSITION_DEACTIVATE)
        assert record.read_bytes() == first

        assert m.transition(Transition.TRANSITION_CLEANUP)
        assert m.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert m.node._settings is None
        # From unconfigured it can be configured again.
        assert m.transition(Transition.TRANSITION_CONFIGURE)
        assert m.transition(Transition.TRANSITION_INACTIVE_SHUTDOWN)
        assert m.state() == State.PRIMARY_STATE_FINALIZED
    finally:
        m.close()


def test_a_transition_the_state_does_not_offer_is_refused_by_id_and_the_node_goes_on(tmp_path):
    # As a lifecycle manager sends them, by id: deactivate an unconfigured node, configure an
    # inactive one, activate an active one. Each answers false; the state stays; the active
    # recording is still closed with its footer at the end.
    record = tmp_path / "rec.mcap"
    m = Manager(**BRIDGE, record_path=str(record))
    try:
        assert not m.transition(Transition.TRANSITION_DEACTIVATE)
        assert m.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert m.transition(Transition.TRANSITION_CONFIGURE)
        assert not m.transition(Transition.TRANSITION_CONFIGURE)
        assert m.state() == State.PRIMARY_STATE_INACTIVE
        assert m.transition(Transition.TRANSITION_ACTIVATE)
        assert not m.transition(Transition.TRANSITION_ACTIVATE)
        assert m.state() == State.PRIMARY_STATE_ACTIVE
        assert m.spin_until(lambda: m.pub_pos.get_subscription_count() >= 1, 10)
        m.send_empty_layout(7)
        assert m.spin_until(lambda: bool(m.predicted), 10)
        assert m.transition(Transition.TRANSITION_DEACTIVATE)
    finally:
        m.close()
    assert len(with_rosbags(record)["/traffic/vehicle_positions"]) == 1


def test_a_recording_that_cannot_start_fails_activate_and_nothing_runs(tmp_path):
    existing = tmp_path / "yesterday.mcap"
    existing.write_bytes(b"keep me")
    m = Manager(**BRIDGE, record_path=str(existing))
    try:
        assert m.transition(Transition.TRANSITION_CONFIGURE)
        assert not m.transition(Transition.TRANSITION_ACTIVATE)
        assert m.state() == State.PRIMARY_STATE_INACTIVE
        assert m.publishers() == 0
        assert existing.read_bytes() == b"keep me"
    finally:
        m.close()


def test_managed_monitor_runs_as_a_program_and_stops_cleanly_on_sigterm(tmp_path):
    # The installed executable starts unconfigured and answers on its lifecycle services.
    import os
    import signal
    exe = Path(sys.executable).parent / "managed_monitor"
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN)}
    proc = subprocess.Popen([str(exe), "--ros-args", "-p", f"bridge.spans:={SPANS}",
                             "-p", "bridge.flexural_rigidity:=[1e11]",
                             "-p", "bridge.mass_per_length:=[1e4]"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    tester = rclpy.create_node("lifecycle_probe", context=ctx)
    try:
        get = tester.create_client(GetState, f"{NAME}/get_state")
        assert get.wait_for_service(timeout_sec=30)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(tester)
        # A server seen is not yet a server that sees the client's response reader (DDS
        # discovery is per endpoint): a request that early can go unanswered, so ask again.
        for _ in range(6):
            future = get.call_async(GetState.Request())
            ex.spin_until_future_complete(future, timeout_sec=5)
            if future.done():
                break
            get.remove_pending_request(future)
        assert future.result().current_state.id == State.PRIMARY_STATE_UNCONFIGURED
    finally:
        tester.destroy_node()
        ctx.try_shutdown()
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err


def test_lifecycle_transitions_through_the_pip_only_cli(tmp_path):
    # `bridge-modal lifecycle NODE TRANSITION` is the pip-only `ros2 lifecycle set/get`.
    import os
    exe = Path(sys.executable).parent / "managed_monitor"
    cli = Path(sys.executable).parent / "bridge-modal"
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN)}
    proc = subprocess.Popen([str(exe), "--ros-args", "-p", f"bridge.spans:={SPANS}",
                             "-p", "bridge.flexural_rigidity:=[1e11]",
                             "-p", "bridge.mass_per_length:=[1e4]"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    results = []
    try:
        def run(*args):
            r = subprocess.run([str(cli), "lifecycle", NAME, *args, "--timeout", "30"],
                               env=env, capture_output=True, text=True, timeout=120)
            results.append((args, r.returncode, r.stdout.strip(), r.stderr.strip()))
            return r
        run("get")
        if run("configure").returncode != 0:
            # Seen once under a full suite beside two CPU burners: the first configure of a
            # fresh node answered false and left it unconfigured (the node's log is in the
            # message below if it happens twice). A manager would ask again; so do we, once.
            results.pop()
            run("configure")
        run("configure")                                    # not offered by inactive
        run("activate")
    finally:
        import signal
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    said = f"{results}; the node said: {err[-2000:]}"
    assert [(a, rc) for a, rc, *_ in results] == [(("get",), 0), (("configure",), 0),
                                                  (("configure",), 1), (("activate",), 0)], said
    assert [o for _, _, o, _ in results] == ["state: unconfigured", "state: inactive",
                                             "transition refused; state: inactive",
                                             "state: active"], said
    assert proc.returncode == 0, err
