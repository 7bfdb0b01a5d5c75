"""The monitor's alarm side over real rclpy and Fast DDS: temperature input, training through
the std_srvs/Trigger services, the baseline file kept across a restart, alarms with
persistence, and bad input that degrades the judgement but never stops the node."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from sensor_msgs.msg import Temperature  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from bridge_modal import solve  # noqa: E402
from bridge_modal.core.model import Bridge, Scenario  # noqa: E402
from bridge_modal.io.identified import identified_statuses  # noqa: E402
from bridge_modal.oma import IdentifiedMode  # noqa: E402
from bridge_modal.ros.messages import status_message  # noqa: E402
from test_node import SPANS, Harness  # noqa: E402

T0 = 1_780_300_800.0          # stamps of the synthetic deployment (s)
WINDOW = 600.0
#: The bare bridge's first three frequencies (the core solver: the oracle of the prediction).
BARE = solve(Scenario(Bridge(tuple(SPANS), 1e11, 1e4)), modes=3).frequencies_hz


def healthy_hz(T: float, rng) -> np.ndarray:
    """What a healthy deck at T °C shows: −0.1 %/°C about 10 °C, 0.05 % noise."""
    return BARE * (1.0 - 1e-3 * (T - 10.0)) * (1.0 + rng.normal(0, 5e-4, 3))


class HealthHarness(Harness):
    def __init__(self, **overrides):
        super().__init__(**overrides)
        self.pub_ident = self.tester.create_publisher(DiagnosticArray, "modal/identified_modes",
                                                      10)
        self.pub_temp = self.tester.create_publisher(Temperature, "environment/temperature", 10)
        self.start = self.tester.create_client(Trigger, "/bridge_modal_monitor/start_training")
        self.stop = self.tester.create_client(Trigger, "/bridge_modal_monitor/stop_training")
        self.windows_sent = 0
        assert self.spin_until(lambda: self.start.service_is_ready() and
                               self.stop.service_is_ready() and
                               self.pub_ident.get_subscription_count() > 0 and
                               self.pub_temp.get_subscription_count() > 0, 10)

    def call(self, client) -> Trigger.Response:
        fut = client.call_async(Trigger.Request())
        assert self.spin_until(fut.done, 10)
        return fut.result()

    def health(self) -> DiagnosticStatus | None:
        for arr in reversed(self.diagnostics):
            for st in arr.status:
                if st.name.endswith(": health"):
                    return st
        return None

    def spans(self) -> DiagnosticStatus | None:
        for arr in reversed(self.diagnostics):
            for st in arr.status:
                if st.name.endswith(": spans"):
                    return st
        return None

    def value(self, st: DiagnosticStatus, key: str) -> str:
        return {kv.key: kv.value for kv in st.values}[key]

    def send_temperature(self, stamp: float, value: float, sensor: str = "deck_1",
                         refused: str = "") -> None:
        """Publish one reading; wait until it is kept or (``refused``) the solver status
        names the refusal."""
        msg = Temperature(temperature=float(value), variance=0.0)
        msg.header.stamp.sec = int(stamp)
        msg.header.stamp.nanosec = int(round((stamp - int(stamp)) * 1e9))
        msg.header.frame_id = sensor
        n = len(self.node._monitor.meas.temperatures)
        self.pub_temp.publish(msg)
        if refused:
            assert self.spin_until(lambda: self.solver_status() is not None and refused in
                                   self.solver_status().message, 5), self.solver_status()
        else:
            assert self.spin_until(lambda: len(self.node._monitor.meas.temperatures) > n, 5)

    def send_window(self, i: int, f_hz: np.ndarray, T: float | None) -> DiagnosticStatus:
        """Window i: its temperature (if any), then the identifier's modes; the health status
        that judged it."""
        a, b = T0 + i * WINDOW, T0 + (i + 1) * WINDOW
        if T is not None:
            self.send_temperature(a + WINDOW / 2, T)
        modes = [IdentifiedMode(float(f), 1e-3, 0.01, math.nan, 0.99, (1.0,), 10) for f in f_hz]
        statuses = identified_statuses("/id", int(a * 1e9), int(b * 1e9), modes, ["a"], 50.0)
        msg = DiagnosticArray(status=[status_message(s) for s in statuses])
        msg.header.stamp.sec = int(b)
        self.pub_ident.publish(msg)
        end = f"{b:.9f}"
        def judged() -> bool:
            # (Before the first /diagnostics there is no health status at all.)
            st = self.health()
            return st is not None and "window_end_s" in {kv.key for kv in st.values} and \
                self.value(st, "window_end_s") == end
        assert self.spin_until(judged, 10), self.health()
        return self.health()


def test_train_through_the_services_then_alarm_and_keep_the_baseline_across_a_restart(
        tmp_path):
    path = tmp_path / "baseline.json"
    rng = np.random.default_rng(3)
    # The drift index off: this test is about one window's novelty and its persistence.
    h = HealthHarness(**{"baseline_file": str(path), "alarm_persistence": [2, 3],
                         "ewma_lambda": 0.0})
    try:
        h.send_layout([], [], stamp=T0 - 1.0)
        h.wait_prediction(BARE)
        assert h.spin_until(lambda: h.health() is not None and
                            "TRAINING needed" in h.health().message, 5)
        assert h.health().level == bytes([1])       # no baseline, no training: a WARN
        assert all(m.level == bytes([3]) and "TRAINING" in m.message for m in h.mode_statuses())
        r = h.call(h.start)
        assert r.success and "training started" in r.message
        r = h.call(h.stop)                                    # too early: training goes on
        assert not r.success and "at least" in r.message
        temps = 10.0 + 12.0 * np.sin(np.arange(40) / 6.0)
        for i, T in enumerate(temps):
            st = h.send_window(i, healthy_hz(T, rng), T)
            assert h.value(st, "state") == "TRAINING"
            assert h.value(st, "training_windows") == str(i + 1 + 0)
        assert not path.exists()
        # Where and how much, meanwhile against the bare model: a span status per window.
        sp = h.spans()
        assert sp is not None and h.value(sp, "against") == "the bare model"
        assert {"ei_change_percent_0", "std_percent_2", "z_1", "attribution"} <= \
            {kv.key for kv in sp.values}
        r = h.call(h.stop)
        assert r.success and str(path) in r.message
        # Until the next window the status says the fit happened, not "no baseline yet".
        assert h.spin_until(lambda: "baseline fitted" in h.health().message, 5), \
            h.health().message
        doc = json.loads(path.read_text())
        assert doc["format"] == "bridge_modal.baseline" and doc["baseline"]["modes"] == [1, 2, 3]
        # The slope it learnt is the deck's: −0.1 %/°C of each frequency (the synthetic truth).
        slopes = np.array([c[1] for c in doc["baseline"]["coefficients"]])
        assert np.allclose(slopes, -1e-3 * BARE, rtol=0.1)
        # Healthy windows at new temperatures are OK; a 2 % drop of mode 1 alarms after 2 of 3.
        st = h.send_window(50, healthy_hz(0.5, rng), 0.5)
        assert st.level == bytes([0]) and h.value(st, "state") == "MONITORING"
        levels = []
        for i in range(51, 54):
            f = healthy_hz(15.0, rng)
            f[0] *= 0.98
            levels.append(h.send_window(i, f, 15.0).level)
        assert levels == [bytes([1]), bytes([2]), bytes([2])]
        assert h.value(h.spans(), "against") == "the baseline"
        assert "ALARM" in h.health().message and "mode 1" in h.health().message
        mode1 = h.mode_statuses()[0]
        assert mode1.level == bytes([2]) and float(h.value(mode1, "z")) < -5
        # A NaN and an absurd temperature are dropped with a WARN; the node goes on.
        h.send_temperature(T0 + 60 * WINDOW, math.nan, refused="must be finite, got nan")
        assert "temperature dropped" in h.solver_status().message
        assert h.solver_status().level == bytes([1])
        h.send_temperature(T0 + 60 * WINDOW + 1, -100.0, refused="-100 °C is outside")
        # A window with no temperature at all is not assessed, and says so.
        h.node._monitor.meas.temperatures = type(h.node._monitor.meas.temperatures)(600.0)
        st = h.send_window(70, healthy_hz(15.0, rng), None)
        assert st.level == bytes([3]) and "no valid temperature" in st.message
        saved = path.read_bytes()
    finally:
        h.close()
    # Restart: the baseline is read back, nothing to train, the file untouched.
    h = HealthHarness(**{"baseline_file": str(path)})
    try:
        h.send_layout([], [], stamp=T0 + 100 * WINDOW)
        h.wait_prediction(BARE)
        assert h.spin_until(lambda: h.health() is not None, 5)
        assert h.value(h.health(), "state") == "MONITORING"
        st = h.send_window(101, healthy_hz(5.0, rng), 5.0)
        assert st.level == bytes([0])
        assert path.read_bytes() == saved
    finally:
        h.close()


def test_a_corrupt_baseline_is_an_error_the_node_runs_and_the_file_is_kept(tmp_path):
    path = tmp_path / "baseline.json"
    path.write_bytes(b'{"format": "bridge_modal.baseline", "version": 1, "base')
    h = HealthHarness(**{"baseline_file": str(path)})
    try:
        h.send_layout([], [], stamp=T0)
        h.wait_prediction(BARE)             # monitoring goes on
        assert h.spin_until(lambda: h.health() is not None, 5)
        st = h.health()
        assert st.level == bytes([2]) and "not valid JSON" in st.message and str(path) in \
            st.message
        assert h.value(st, "state") == "NO_BASELINE"
        # A parameter update cannot point the node at another file behind its back.
        from rclpy.parameter import Parameter
        res = h.node.set_parameters([Parameter("baseline_file", value=str(tmp_path / "x"))])
        assert not res[0].successful and "read-only" in res[0].reason
    finally:
        h.close()
    assert path.read_bytes() == b'{"format": "bridge_modal.baseline", "version": 1, "base'


def test_a_window_heard_twice_is_judged_once(tmp_path):
    # A latched (transient-local) identifier is heard on both of the monitor's subscriptions:
    # the window is collected for training once, not twice.
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    h = HealthHarness(**{"baseline_file": str(tmp_path / "b.json"),
                         "baseline_training_windows": 500})
    try:
        latched = h.tester.create_publisher(
            DiagnosticArray, "modal/identified_modes",
            QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        assert h.spin_until(lambda: latched.get_subscription_count() >= 2, 10)
        h.send_layout([], [], stamp=T0 - 1.0)
        h.wait_prediction(BARE)
        a, b = T0, T0 + WINDOW
        h.send_temperature(a + WINDOW / 2, 10.0)
        modes = [IdentifiedMode(float(f), 1e-3, 0.01, math.nan, 0.99, (1.0,), 10) for f in BARE]
        statuses = identified_statuses("/id", int(a * 1e9), int(b * 1e9), modes, ["a"], 50.0)
        latched.publish(DiagnosticArray(status=[status_message(s) for s in statuses]))
        assert h.spin_until(lambda: h.health() is not None and
                            h.value(h.health(), "training_windows") == "1", 10)
        h.spin_until(lambda: False, 1.0)             # the second delivery has come meanwhile
        assert h.value(h.health(), "training_windows") == "1"
        assert "no prediction covers" not in (h.solver_status().message or "")
    finally:
        h.close()


def test_a_device_as_baseline_file_is_an_error_and_the_node_runs():
    # /dev/zero reports size 0 and never ends: refused unread, not a MemoryError.
    h = HealthHarness(**{"baseline_file": "/dev/zero"})
    try:
        h.send_layout([], [], stamp=T0)
        h.wait_prediction(BARE)
        assert h.spin_until(lambda: h.health() is not None, 5)
        st = h.health()
        assert st.level == bytes([2]) and "not a regular file" in st.message
    finally:
        h.close()


def test_an_intervention_through_the_pip_only_cli_and_the_promise_on_the_status(tmp_path):
    # `bridge-modal call` is the pip-only `ros2 service call … std_srvs/srv/Trigger`.
    import os
    import subprocess
    import sys
    from pathlib import Path
    from test_node import DOMAIN
    path = tmp_path / "baseline.json"
    rng = np.random.default_rng(5)
    h = HealthHarness(**{"baseline_file": str(path), "baseline_training_windows": 40})
    try:
        h.send_layout([], [], stamp=T0 - 1.0)
        h.wait_prediction(BARE)
        temps = 10.0 + 12.0 * np.sin(np.arange(41) / 6.0)
        for i, T in enumerate(temps):
            st = h.send_window(i, healthy_hz(T, rng), T)
        values = {kv.key: kv.value for kv in st.values}
        assert values["state"] == "MONITORING"
        # 40 windows hold no rate near one false alarm per 30 days: said on the status.
        assert values["promise"].startswith("promise NOT verified") and \
            "promise NOT verified" in st.message
        assert float(values["supported_rate_per_window"]) > float(
            values["stated_rate_per_window"])
        lo, hi = (float(x) for x in values["rate_interval_per_window"].split("…"))
        assert 0 <= lo <= hi <= 1
        exe = Path(sys.executable).parent / "bridge-modal"
        proc = subprocess.Popen([str(exe), "call", "/bridge_modal_monitor/record_intervention",
                                 "--timeout", "30"], env={**os.environ,
                                                          "ROS_DOMAIN_ID": str(DOMAIN)},
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert h.spin_until(lambda: proc.poll() is not None, 60)
        out, err = proc.communicate()
        assert proc.returncode == 0, err
        assert out.startswith("success: intervention at") and "new training segment" in out
        st = h.send_window(60, healthy_hz(12.0, rng), 12.0)
        assert h.value(st, "state") == "TRAINING" and h.value(st, "training_windows") == "1"
        # No server: one line naming the service, exit 2.
        r = subprocess.run([str(exe), "call", "/nobody/here", "--timeout", "1"],
                           env={**os.environ, "ROS_DOMAIN_ID": str(DOMAIN)},
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "/nobody/here" in r.stderr
    finally:
        h.close()
