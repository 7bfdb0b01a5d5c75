"""The ROS 2 node over real rclpy and Fast DDS: headless, no launch files, a private context per
test on this run's domain id (the Makefile picks one per run), localhost discovery only."""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from bridge_modal import BridgeModalError, solve  # noqa: E402
from bridge_modal.core.model import Bridge, Scenario, Vehicle  # noqa: E402
from bridge_modal.io.scenario import load_vehicle_classes  # noqa: E402
from bridge_modal.ros.node import ModalMonitor  # noqa: E402
from conftest import ANCHOR_VEHICLE, ROOT  # noqa: E402

DOMAIN = int(os.environ.get("ROS_DOMAIN_ID", "42"))
CLASSES = ROOT / "config" / "vehicle_classes.yaml"
SPANS = [30.0, 40.0, 30.0]


def expected_bridge_hz(vehicles: list[tuple[str, float, dict]], modes: int = 3) -> np.ndarray:
    """The core solver's lowest bridge-dominated frequencies for the same layout (oracle)."""
    sc = Scenario(Bridge(tuple(SPANS), 1e11, 1e4),
                  tuple(Vehicle(id=i, x=x, **p) for i, x, p in vehicles))
    r = solve(sc, max_frequency_hz=60.0)
    return r.bridge_frequencies_hz[:modes]


class Harness:
    """A private context, the node under test and a tester node talking to it over DDS."""

    def __init__(self, **overrides):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN)
        params = {"bridge.spans": SPANS, "bridge.flexural_rigidity": [1e11],
                  "bridge.mass_per_length": [1e4], "modes": 3,
                  "vehicle_classes_file": str(CLASSES), "max_solve_rate_hz": 200.0}
        params.update(overrides)
        self.node = ModalMonitor(context=self.ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        self.tester = rclpy.create_node("tester", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.tester)
        qos_params = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_pos = self.tester.create_publisher(JointState, "traffic/vehicle_positions", 10)
        self.pub_par = self.tester.create_publisher(DiagnosticArray,
                                                    "traffic/vehicle_parameters", qos_params)
        self.pub_meas = self.tester.create_publisher(Float64MultiArray,
                                                     "modal/measured_frequencies", 10)
        self.predicted: list[list[float]] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.tester.create_subscription(Float64MultiArray, "modal/predicted_frequencies",
                                        lambda m: self.predicted.append(list(m.data)), 10)
        self.tester.create_subscription(DiagnosticArray, "/diagnostics",
                                        lambda m: self.diagnostics.append(m), 50)
        self.spin_until(lambda: self.pub_pos.get_subscription_count() > 0
                        and self.tester.count_publishers("modal/predicted_frequencies") > 0, 10)

    def spin_until(self, cond, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            self.ex.spin_once(timeout_sec=0.02)
        return cond()

    def send_parameters(self, vehicles: dict[str, dict]) -> None:
        msg = DiagnosticArray()
        for vid, values in vehicles.items():
            msg.status.append(DiagnosticStatus(name=vid, values=[
                KeyValue(key=k, value=repr(v) if not isinstance(v, str) else v)
                for k, v in values.items()]))
        self.pub_par.publish(msg)
        good = [vid for vid, v in vehicles.items()]
        self.spin_until(lambda: all(vid in self.node._monitor.traffic.params for vid in good)
                        or self.solver_status() is not None
                        and "parameters dropped" in self.solver_status().message, 5.0)

    def send_layout(self, names, positions, stamp: float = 1.0) -> None:
        msg = JointState(name=list(names), position=[float(p) for p in positions])
        msg.header.stamp.sec = int(stamp)
        msg.header.stamp.nanosec = int((stamp - int(stamp)) * 1e9)
        self.pub_pos.publish(msg)

    def wait_prediction(self, expected: np.ndarray, timeout: float = 10.0) -> list[float]:
        ok = self.spin_until(lambda: self.predicted and len(self.predicted[-1]) == len(expected)
                             and np.allclose(self.predicted[-1], expected, rtol=1e-9), timeout)
        assert ok, (self.predicted[-3:], expected)
        return self.predicted[-1]

    def solver_status(self) -> DiagnosticStatus | None:
        for arr in reversed(self.diagnostics):
            for st in arr.status:
                if st.name.endswith(": solver"):
                    return st
        return None

    def mode_statuses(self) -> list[DiagnosticStatus]:
        for arr in reversed(self.diagnostics):
            modes = [st for st in arr.status if ": mode " in st.name]
            if modes:
                return modes
        return []

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.tester.destroy_node()
        self.ctx.try_shutdown()


@pytest.fixture
def h():
    harness = Harness()
    yield harness
    harness.close()


TRUCK = dict(ANCHOR_VEHICLE)
CLASS_CAR = load_vehicle_classes(CLASSES)["car"]


def test_prediction_equals_the_core_solver(h):
    h.send_parameters({"A": TRUCK, "B": {"class": "car"}})
    h.send_layout(["A", "B"], [12.5, 47.5], stamp=12.25)
    got = h.wait_prediction(expected_bridge_hz([("A", 12.5, TRUCK), ("B", 47.5, CLASS_CAR)]))
    assert len(got) == 3
    # Diagnostics are stamped now (the node's clock), the layout's stamp is a value.
    assert h.spin_until(lambda: h.solver_status() is not None and {
        kv.key: kv.value for kv in h.solver_status().values}["layout_stamp_s"] == "12.250000000")
    assert abs(h.diagnostics[-1].header.stamp.sec - time.time()) < 60
    assert h.solver_status().level == DiagnosticStatus.OK


@pytest.mark.parametrize("factor, level", [(1.004, DiagnosticStatus.OK),
                                           (1.02, DiagnosticStatus.WARN),
                                           (0.96, DiagnosticStatus.ERROR)])
def test_measured_comparison_levels(h, factor, level):
    h.send_parameters({"A": TRUCK})
    h.send_layout(["A"], [12.5])
    pred = np.array(h.wait_prediction(expected_bridge_hz([("A", 12.5, TRUCK)])))
    assert all(st.level == DiagnosticStatus.STALE for st in h.mode_statuses())
    measured = pred * factor
    h.pub_meas.publish(Float64MultiArray(data=list(measured)))
    assert h.spin_until(lambda: h.mode_statuses() and all(
        st.level == level for st in h.mode_statuses()))
    st = {kv.key: kv.value for kv in h.mode_statuses()[0].values}
    assert float(st["measured_hz"]) == pytest.approx(measured[0], rel=1e-5)
    assert float(st["deviation_percent"]) == pytest.approx((factor - 1) * 100, rel=1e-4)
    bare = float(st["bare_hz"])
    assert float(st["compensated_hz"]) == pytest.approx(measured[0] * bare / pred[0], rel=1e-5)
    assert float(st["traffic_shift_percent"]) == pytest.approx((pred[0] - bare) / bare * 100,
                                                               rel=1e-4)


def test_vehicles_entering_and_leaving(h):
    h.send_parameters({"A": TRUCK, "B": TRUCK})
    h.send_layout(["A"], [12.5])
    h.wait_prediction(expected_bridge_hz([("A", 12.5, TRUCK)]))
    h.send_layout(["A", "B"], [13.0, 47.5])
    h.wait_prediction(expected_bridge_hz([("A", 13.0, TRUCK), ("B", 47.5, TRUCK)]))
    h.send_layout(["B"], [48.0])
    h.wait_prediction(expected_bridge_hz([("B", 48.0, TRUCK)]))
    h.send_layout([], [])
    h.wait_prediction(expected_bridge_hz([]))


def test_small_moves_do_not_resolve(h):
    h.send_parameters({"A": TRUCK})
    h.send_layout(["A"], [12.5])
    h.wait_prediction(expected_bridge_hz([("A", 12.5, TRUCK)]))
    n = len(h.predicted)
    h.send_layout(["A"], [12.52])          # within the 5 cm tolerance
    h.spin_until(lambda: False, 0.5)
    assert len(h.predicted) == n


BAD_LAYOUTS = [
    (["A", "B"], [1.0], "2 names but 1 positions"),
    (["A"], [math.nan], "x: must be finite"),
    (["A", "A"], [1.0, 5.0], "duplicate id 'A'"),
    (["ghost"], [3.0], "no parameters received and no default_vehicle_class"),
    ([f"v{i}" for i in range(10000)], [1.0] * 10000, "10000 vehicles in one layout"),
]


@pytest.mark.parametrize("names, positions, needle", BAD_LAYOUTS,
                         ids=["lengths", "nan", "duplicate", "unknown", "10000"])
def test_bad_layout_is_dropped_and_the_next_is_handled(h, names, positions, needle):
    h.send_parameters({"A": TRUCK, "B": TRUCK})
    h.send_layout(["A"], [12.5])
    first = h.wait_prediction(expected_bridge_hz([("A", 12.5, TRUCK)]))
    h.send_layout(names, positions)
    assert h.spin_until(lambda: h.solver_status() is not None
                        and needle in h.solver_status().message), h.solver_status()
    assert h.solver_status().level == DiagnosticStatus.WARN
    assert h.node.latest_prediction().predicted_hz == tuple(first)
    h.send_layout(["A", "B"], [20.0, 60.0])
    h.wait_prediction(expected_bridge_hz([("A", 20.0, TRUCK), ("B", 60.0, TRUCK)]))


@pytest.mark.parametrize("values, needle", [
    ({**TRUCK, "body_mass": -1.0}, "body_mass: must be > 0"),
    ({**TRUCK, "cg_fraction": 1.2}, "cg_fraction: must lie in (0, 1)"),
    ({**TRUCK, "wheelbase": "long"}, "wheelbase: expected a decimal number, got 'long'"),
    ({"class": "spaceship"}, "unknown vehicle class 'spaceship'"),
    ({"body_mass": 1000.0}, "missing parameter"),
])
def test_bad_vehicle_parameters_are_dropped(h, values, needle):
    h.send_parameters({"A": TRUCK})
    h.send_layout(["A"], [12.5])
    h.wait_prediction(expected_bridge_hz([("A", 12.5, TRUCK)]))
    h.send_parameters({"A": values})
    assert h.spin_until(lambda: h.solver_status() is not None
                        and needle in h.solver_status().message), h.solver_status()
    # A keeps its good parameters; the next good message is handled.
    h.send_parameters({"A": {"class": "car"}})
    h.wait_prediction(expected_bridge_hz([("A", 12.5, CLASS_CAR)]))


@pytest.mark.parametrize("data, needle", [([5.0, 2.0], "must be ascending"),
                                          ([-1.0, 2.0], "must be > 0 Hz"),
                                          ([math.inf], "must be finite")])
def test_bad_measurements_are_dropped(h, data, needle):
    h.send_parameters({"A": TRUCK})
    h.send_layout(["A"], [12.5])
    pred = h.wait_prediction(expected_bridge_hz([("A", 12.5, TRUCK)]))
    h.pub_meas.publish(Float64MultiArray(data=data))
    assert h.spin_until(lambda: h.solver_status() is not None
                        and needle in h.solver_status().message)
    h.pub_meas.publish(Float64MultiArray(data=list(pred)))
    assert h.spin_until(lambda: h.mode_statuses() and all(
        st.level == DiagnosticStatus.OK for st in h.mode_statuses()))


def test_burst_coalesces_to_the_newest_layout(h):
    h.send_parameters({"A": TRUCK, "B": TRUCK})
    h.send_layout(["A"], [1.0])
    h.wait_prediction(expected_bridge_hz([("A", 1.0, TRUCK)]))
    x = 1.0
    sent = 0
    for sent in range(1, 1501):                          # a burst of 1500 layouts
        x = 1.0 + (sent % 800) * 0.1
        h.send_layout(["A", "B"], [x, 100.0 - x], stamp=10.0 + sent * 1e-3)
        h.ex.spin_once(timeout_sec=0.0)
    final = expected_bridge_hz([("A", x, TRUCK), ("B", 100.0 - x, TRUCK)])
    h.wait_prediction(final, timeout=15.0)
    # Far fewer solves than layouts, no backlog: the node never queues stale layouts.
    assert h.node._monitor.solves < sent / 2
    assert h.node._monitor.pending is None


def test_solve_rate_is_capped():
    """max_solve_rate_hz is a hard cap: layouts arriving during the interval only replace the
    pending one (they used to cut the wait short)."""
    h = Harness(max_solve_rate_hz=4.0)
    try:
        h.send_parameters({"A": TRUCK})
        h.send_layout(["A"], [1.0])
        h.wait_prediction(expected_bridge_hz([("A", 1.0, TRUCK)]))
        solves0, start = h.node._monitor.solves, time.monotonic()
        for sent in range(125):                           # 125 distinct layouts, ~50/s
            h.send_layout(["A"], [2.0 + 0.5 * sent], stamp=20.0 + sent * 0.02)
            h.spin_until(lambda: False, 0.02)
        elapsed = time.monotonic() - start
        solves = h.node._monitor.solves - solves0
        # The cap bounds the solves by the time that passed, however long that was.
        assert 1 <= solves <= 4.0 * elapsed + 2
    finally:
        h.close()


def test_invalid_parameters_at_start_and_rejected_updates():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    try:
        with pytest.raises(BridgeModalError, match=r"bridge.spans\[1\]: must be > 0"):
            ModalMonitor(context=ctx, parameter_overrides=[
                Parameter("bridge.spans", value=[30.0, -1.0]),
                Parameter("bridge.flexural_rigidity", value=[1e11]),
                Parameter("bridge.mass_per_length", value=[1e4])])
        node = ModalMonitor(context=ctx, parameter_overrides=[
            Parameter("bridge.spans", value=[30.0]),
            Parameter("bridge.flexural_rigidity", value=[1e11]),
            Parameter("bridge.mass_per_length", value=[1e4])])
        res = node.set_parameters([Parameter("warn_deviation_percent", value=5.0)])
        assert not res[0].successful
        assert "error_deviation_percent: must be ≥ warn_deviation_percent" in res[0].reason
        # Outside the descriptor's range: rclpy refuses it, naming the parameter and value.
        res = node.set_parameters([Parameter("modes", value=0)])
        assert not res[0].successful and "modes out of range" in res[0].reason \
            and "value: 0" in res[0].reason
        res = node.set_parameters([Parameter("bridge.spans", value=[30.0, 30.0])])
        assert res[0].successful
        assert list(node.get_parameter("bridge.spans").value) == [30.0, 30.0]
        node.destroy_node()
    finally:
        ctx.try_shutdown()


def test_a_bad_file_in_a_parameter_update_is_rejected_and_the_node_goes_on(h, tmp_path):
    # A Latin-1 or a 5000-deep YAML used to escape the callback and kill the node.
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("car: {body_mass: 1200.0}  # Zürich\n".encode("latin-1"))
    deep = tmp_path / "deep.yaml"
    deep.write_text("car: " + "[" * 5000 + "]" * 5000 + "\n")
    for path, needle in ((latin, "not UTF-8"), (deep, "deep")):
        (res,) = h.node.set_parameters([Parameter("vehicle_classes_file", value=str(path))])
        assert not res.successful and needle in res.reason, res.reason
        assert h.node.get_parameter("vehicle_classes_file").value == str(CLASSES)
    h.send_layout(["c"], [10.0], stamp=2.0)
    h.send_parameters({"c": {"class": "car"}})
    classes = load_vehicle_classes(CLASSES)
    h.wait_prediction(expected_bridge_hz([("c", 10.0, classes["car"])]))


def test_a_failing_solve_is_an_error_the_last_prediction_stays_and_the_next_is_solved(h):
    # Fault injection into the core (not into ROS): the solve of one layout raises.
    bare = expected_bridge_hz([])
    h.send_layout([], [], stamp=1.0)
    h.wait_prediction(bare)
    real = h.node._monitor.predictor.predict

    def broken(scenario):
        raise FloatingPointError("overflow in the count")
    h.node._monitor.predictor.predict = broken
    truck = load_vehicle_classes(CLASSES)["anchor_truck"]
    h.send_parameters({"t": {"class": "anchor_truck"}})
    h.send_layout(["t"], [12.0], stamp=2.0)
    assert h.spin_until(lambda: h.solver_status() is not None and
                        "solve failed (FloatingPointError)" in h.solver_status().message, 10)
    assert h.solver_status().level == DiagnosticStatus.ERROR
    assert np.allclose(h.node.latest_prediction().predicted_hz, bare, rtol=1e-12)
    h.node._monitor.predictor.predict = real
    h.send_layout(["t"], [13.0], stamp=3.0)
    h.wait_prediction(expected_bridge_hz([("t", 13.0, truck)]))
    assert h.spin_until(lambda: h.solver_status().level == DiagnosticStatus.OK, 5)


def test_a_traffic_system_that_publishes_best_effort_is_heard(h):
    # Positions as sensor data (best effort) and announcements best effort: both heard, and
    # the prediction is the core solver's for the announced vehicle.
    from rclpy.qos import qos_profile_sensor_data
    pos = h.tester.create_publisher(JointState, "traffic/vehicle_positions",
                                    qos_profile_sensor_data)
    par = h.tester.create_publisher(DiagnosticArray, "traffic/vehicle_parameters",
                                    qos_profile_sensor_data)
    assert h.spin_until(lambda: pos.get_subscription_count() > 0 and
                        par.get_subscription_count() > 0, 10)
    msg = DiagnosticArray(status=[DiagnosticStatus(name="be-truck", values=[
        KeyValue(key="class", value="anchor_truck")])])
    par.publish(msg)
    assert h.spin_until(lambda: "be-truck" in h.node._monitor.traffic.params, 5)
    layout = JointState(name=["be-truck"], position=[33.0])
    layout.header.stamp.sec = 50
    pos.publish(layout)
    truck = load_vehicle_classes(CLASSES)["anchor_truck"]
    h.wait_prediction(expected_bridge_hz([("be-truck", 33.0, truck)]))


def test_a_subscriber_asking_for_a_qos_the_node_does_not_offer_is_said_on_the_status(h):
    # A transient-local reader of the (volatile) predictions hears nothing: the status says
    # so, not only rclpy's log.
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    h.tester.create_subscription(Float64MultiArray, "modal/predicted_frequencies",
                                 lambda m: None, latched)
    assert h.spin_until(lambda: h.solver_status() is not None and
                        "request a QoS" in h.solver_status().message, 10), h.solver_status()
    st = h.solver_status()
    assert st.level == DiagnosticStatus.WARN and "durability" in st.message


def test_a_very_soft_light_vehicle_is_solved_and_said_not_dropped(h):
    # Beyond road vehicles, inside what the solver handles: solved (the core solver's
    # prediction), and no "parameters dropped".
    soft = dict(TRUCK, body_mass=0.5, body_pitch_inertia=0.005, wheel_mass_1=0.05,
                wheel_mass_2=0.05, suspension_stiffness_1=1.0, suspension_stiffness_2=1.0)
    h.send_parameters({"kite": soft})
    assert "kite" in h.node._monitor.traffic.params
    h.send_layout(["kite"], [20.0], stamp=3.0)
    h.wait_prediction(expected_bridge_hz([("kite", 20.0, soft)]))
    st = h.solver_status()
    assert st is None or "dropped" not in st.message
