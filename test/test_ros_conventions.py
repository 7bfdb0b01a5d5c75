"""ROS conventions a monitoring stack relies on, over real rclpy and Fast DDS: vehicle
parameters from volatile publishers and for late joiners, the default-class fallback named,
and the node's clock under use_sim_time."""

from __future__ import annotations

import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from conftest import ROOT  # noqa: E402
from test_node import CLASS_CAR, TRUCK, Harness, expected_bridge_hz  # noqa: E402


def announcement(vid: str, values: dict) -> DiagnosticArray:
    return DiagnosticArray(status=[DiagnosticStatus(name=vid, values=[
        KeyValue(key=k, value=repr(v) if not isinstance(v, str) else v)
        for k, v in values.items()])])


def test_parameters_from_a_volatile_publisher_are_received():
    # `ros2 topic pub` and many drivers publish volatile: a transient-local reader alone would
    # never match them.
    h = Harness()
    try:
        pub = h.tester.create_publisher(DiagnosticArray, "traffic/vehicle_parameters",
                                        QoSProfile(depth=10,
                                                   reliability=ReliabilityPolicy.RELIABLE,
                                                   durability=DurabilityPolicy.VOLATILE))
        assert h.spin_until(lambda: pub.get_subscription_count() >= 1, 10)
        pub.publish(announcement("T", TRUCK))
        assert h.spin_until(lambda: "T" in h.node._monitor.traffic.params, 10)
        h.send_layout(["T"], [20.0], stamp=3.0)
        h.wait_prediction(expected_bridge_hz([("T", 20.0, TRUCK)]))
    finally:
        h.close()


def test_a_late_joiner_gets_every_announcement_the_publisher_holds():
    # 150 one-vehicle announcements before the node starts; the traffic system's latched
    # publisher holds 200. The node used to keep the last 100 and model the first 50 as cars.
    import rclpy as r
    from test_node import DOMAIN
    ctx = r.Context()
    r.init(context=ctx, domain_id=DOMAIN)
    traffic = r.create_node("traffic_system", context=ctx)
    pub = traffic.create_publisher(DiagnosticArray, "traffic/vehicle_parameters",
                                   QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE,
                                              durability=DurabilityPolicy.TRANSIENT_LOCAL))
    for i in range(150):
        pub.publish(announcement(f"v{i}", TRUCK if i < 50 else {"class": "car"}))
    h = Harness(default_vehicle_class="car")
    try:
        h.ex.add_node(traffic)
        assert h.spin_until(lambda: len(h.node._monitor.traffic.params) == 150, 15), \
            len(h.node._monitor.traffic.params)
        h.send_layout(["v0", "v120"], [10.0, 60.0], stamp=4.0)
        h.wait_prediction(expected_bridge_hz([("v0", 10.0, TRUCK), ("v120", 60.0, CLASS_CAR)]))
        assert h.node._monitor.traffic.defaulted == set()
    finally:
        h.ex.remove_node(traffic)
        h.close()
        traffic.destroy_node()
        ctx.try_shutdown()


def test_a_vehicle_modelled_as_the_default_class_is_named_until_its_parameters_come():
    h = Harness(default_vehicle_class="car")
    try:
        h.send_layout(["X"], [30.0], stamp=5.0)
        h.wait_prediction(expected_bridge_hz([("X", 30.0, CLASS_CAR)]))

        def default_value():
            st = h.solver_status()
            return None if st is None else {kv.key: kv.value for kv in st.values}.get(
                "vehicles_default_class")
        assert h.spin_until(lambda: default_value() == "X", 5)
        h.send_parameters({"X": TRUCK})
        h.wait_prediction(expected_bridge_hz([("X", 30.0, TRUCK)]))
        assert h.spin_until(lambda: default_value() == "", 5)
    finally:
        h.close()


def test_measurements_age_on_the_node_clock_under_sim_time():
    # A bag replayed slowly: simulated time stands still while the wall clock runs. With a 1 s
    # timeout, two wall seconds must not make the modes STALE; two simulated seconds must.
    h = Harness(use_sim_time=True, measurement_timeout_s=1.0)
    try:
        clock = h.tester.create_publisher(Clock, "/clock", 10)
        assert h.spin_until(lambda: clock.get_subscription_count() >= 1, 10)

        def tick(sec: int) -> None:
            clock.publish(Clock(clock=Time(sec=sec)))
            assert h.spin_until(lambda: h.node.get_clock().now().nanoseconds == sec * 10**9, 5)
        tick(100)
        h.send_layout([], [], stamp=100.0)
        bare = expected_bridge_hz([])
        h.wait_prediction(bare)
        h.pub_meas.publish(Float64MultiArray(data=list(bare)))
        assert h.spin_until(lambda: h.mode_statuses() and all(
            m.level == DiagnosticStatus.OK for m in h.mode_statuses()), 5)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 2.0:            # wall time passes, sim time does not
            h.ex.spin_once(timeout_sec=0.05)
        def fresh_levels():
            n = len(h.diagnostics)
            h.node._publish_diagnostics()
            assert h.spin_until(lambda: len(h.diagnostics) > n, 5)
            return [m.level for m in h.mode_statuses()]
        assert fresh_levels() == [DiagnosticStatus.OK] * 3
        tick(103)                                     # three simulated seconds later
        assert fresh_levels() == [DiagnosticStatus.STALE] * 3
        assert np.isfinite(float({kv.key: kv.value for kv in h.mode_statuses()[0].values}[
            "predicted_hz"]))
    finally:
        h.close()


def test_recording_log_time_follows_the_node_clock_under_sim_time(tmp_path):
    # Recorded from a replay with use_sim_time: 180 simulated seconds are 180 s in the bag,
    # however fast the replay ran.
    from bridge_modal.io.bag import read_bag
    path = tmp_path / "rec.mcap"
    h = Harness(use_sim_time=True, record_path=str(path), default_vehicle_class="car")
    try:
        clock = h.tester.create_publisher(Clock, "/clock", 10)
        assert h.spin_until(lambda: clock.get_subscription_count() >= 1, 10)
        # A layout before any /clock: the node's clock still reads 0.
        h.send_layout(["c"], [5.0], stamp=900.0)
        assert h.spin_until(lambda: len(h.node._recorder._early) >= 1, 5)
        for sec, x in ((1000, 10.0), (1180, 20.0)):
            clock.publish(Clock(clock=Time(sec=sec)))
            assert h.spin_until(lambda: h.node.get_clock().now().nanoseconds == sec * 10**9, 5)
            h.send_layout(["c"], [x], stamp=float(sec))
            assert h.spin_until(lambda: h.node.latest_prediction() is not None and
                                h.node.latest_prediction().stamp_ns == sec * 10**9, 5)
            h.spin_until(lambda: False, 0.3)
    finally:
        h.close()
    t = [m.log_time_ns for m in read_bag(path) if m.topic.endswith("vehicle_positions")]
    assert [round(x * 1e-9) for x in t] == [1000, 1000, 1180]
    # What came before the first /clock (the node's own /diagnostics at simulated time 0) is
    # held and written at the first simulated time, not at 1970.
    every = [m.log_time_ns for m in read_bag(path)]
    assert every and min(every) >= 1000 * 10**9


def test_parameters_given_at_start_only_are_read_only_in_their_descriptors():
    h = Harness()
    try:
        for name in ("record_path", "baseline_file"):
            (d,) = h.node.describe_parameters([name])
            assert d.read_only
        (d,) = h.node.describe_parameters(["modes"])
        assert not d.read_only
    finally:
        h.close()


def test_a_second_node_with_the_same_name_is_warned_about():
    from rclpy.parameter import Parameter
    from bridge_modal.ros.node import ModalMonitor
    h = Harness()
    twin = ModalMonitor(context=h.ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in {"bridge.spans": [20.0], "bridge.flexural_rigidity":
                                           [1e9], "bridge.mass_per_length": [1e3]}.items()])
    try:
        h.ex.add_node(twin)
        assert h.spin_until(lambda: h.solver_status() is not None and
                            "2 nodes named /bridge_modal_monitor" in h.solver_status().message,
                            10), h.solver_status()
        assert h.solver_status().level == DiagnosticStatus.WARN
    finally:
        h.ex.remove_node(twin)
        twin.destroy_node()
        h.close()


def test_a_warning_from_a_bad_message_is_cleared_by_good_data_of_its_kind():
    # A NaN measurement warns; the next good measurement clears it, without a new layout.
    h = Harness()
    try:
        h.send_layout([], [], stamp=7.0)
        bare = expected_bridge_hz([])
        h.wait_prediction(bare)
        h.pub_meas.publish(Float64MultiArray(data=[float("nan")]))
        assert h.spin_until(lambda: h.solver_status() is not None and
                            "measured frequencies dropped" in h.solver_status().message, 5)
        h.pub_meas.publish(Float64MultiArray(data=list(bare)))
        assert h.spin_until(lambda: h.solver_status().level == DiagnosticStatus.OK and
                            h.solver_status().message == "solved", 5), h.solver_status()
    finally:
        h.close()


def test_two_bridges_on_one_graph_record_and_report_only_their_own_statuses(tmp_path):
    from rclpy.parameter import Parameter
    from bridge_modal.cli import main
    from bridge_modal.io.bag import read_bag
    from bridge_modal.ros.node import ModalMonitor
    path = tmp_path / "a.mcap"
    h = Harness(record_path=str(path))
    other = ModalMonitor(context=h.ctx, namespace="bridge_b", parameter_overrides=[
        Parameter(k, value=v) for k, v in {"bridge.spans": [20.0], "bridge.flexural_rigidity":
                                           [1e10], "bridge.mass_per_length": [1e4]}.items()])
    try:
        h.ex.add_node(other)
        h.send_layout([], [], stamp=8.0)
        h.wait_prediction(expected_bridge_hz([]))
        assert h.spin_until(lambda: any(st.hardware_id == "/bridge_b/bridge_modal_monitor"
                                        for d in h.diagnostics for st in d.status), 10)
        h.spin_until(lambda: False, 1.5)
    finally:
        h.ex.remove_node(other)
        other.destroy_node()
        h.close()
    ids = {st.hardware_id for m in read_bag(path) if m.topic == "/diagnostics"
           for st in m.message.status}
    assert ids == {"/bridge_modal_monitor"}
    assert main(["report", str(path), "--csv", str(tmp_path / "r.csv")]) == 0


def test_statuses_are_named_as_diagnostic_updater_names_them_with_the_bridge_id(tmp_path):
    from rclpy.parameter import Parameter
    # diagnostic_updater: name "<node name>: <task>" (no namespace, no leading slash),
    # hardware_id the device — here the bridge_id parameter. The recording keeps this
    # node's own statuses by both.
    from bridge_modal.io.bag import read_bag
    path = tmp_path / "a.mcap"
    h = Harness(record_path=str(path), bridge_id="A12 river crossing")
    try:
        h.send_layout([], [], stamp=8.0)
        h.wait_prediction(expected_bridge_hz([]))
        assert h.spin_until(lambda: h.solver_status() is not None, 5)
        names = {st.name for d in h.diagnostics for st in d.status
                 if st.hardware_id == "A12 river crossing"}
        assert "bridge_modal_monitor: solver" in names
        assert {f"bridge_modal_monitor: mode {k}" for k in range(1, 4)} <= names
        assert not any(n.startswith("/") for n in names)
        r = h.node.set_parameters([Parameter("bridge_id", value="other")])[0]
        assert not r.successful and "bridge_id" in r.reason
        # The recorder hears /diagnostics over DDS like anyone: on a busy machine, wait until
        # it has written some before closing.
        writer = h.node._recorder._writer
        assert h.spin_until(lambda: writer._sequence.get("/diagnostics", 0) >= 2, 20)
    finally:
        h.close()
    ids = {st.hardware_id for m in read_bag(path) if m.topic == "/diagnostics"
           for st in m.message.status}
    assert ids == {"A12 river crossing"}


def test_report_of_a_bag_with_two_monitors_asks_which_and_gives_each_its_own(tmp_path):
    from bridge_modal.cli import main
    from bridge_modal.io.bag import QoS, BagWriter
    path = tmp_path / "both.mcap"

    def statuses(prefix, f):
        return [{"level": 0, "name": f"{prefix}: solver", "message": "solved",
                 "hardware_id": prefix, "values": [{"key": "vehicles_on_deck", "value": "0"}]},
                {"level": 0, "name": f"{prefix}: mode 1", "message": "", "hardware_id": prefix,
                 "values": [{"key": "predicted_hz", "value": repr(f)},
                            {"key": "bare_hz", "value": repr(f)}]}]
    with BagWriter(path) as w:
        w.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QoS())
        for i in range(6):
            prefix, f = ("/a/bridge_modal_monitor", 4.0) if i % 3 else ("/b/bridge_modal_monitor",
                                                                        9.0)
            w.write("/diagnostics", {"header": {"stamp": {"sec": i, "nanosec": 0},
                                                "frame_id": ""},
                                     "status": statuses(prefix, f)}, (i + 1) * 10**9)
    assert main(["report", str(path)]) == 2
    for node, rows in (("/a/bridge_modal_monitor", 4), ("/b/bridge_modal_monitor", 2)):
        csv_path = tmp_path / f"{rows}.csv"
        assert main(["report", str(path), "--node", node, "--csv", str(csv_path)]) == 0
        lines = csv_path.read_text().splitlines()[1:]
        assert len(lines) == rows
        assert all(line.split(",")[3] == ("4" if rows == 4 else "9") for line in lines)


# A stamp at today's epoch whose nanoseconds a float second cannot hold (1765000000.123456789 s
# as a double is ...123456716).
EPOCH_SEC, EPOCH_NSEC = 1_765_000_000, 123_456_789


def test_a_layout_stamp_comes_back_exactly_in_the_nanosecond():
    from sensor_msgs.msg import JointState
    assert f"{EPOCH_SEC + EPOCH_NSEC * 1e-9:.9f}" != f"{EPOCH_SEC}.{EPOCH_NSEC:09d}"
    h = Harness()
    try:
        msg = JointState(name=[], position=[])
        msg.header.stamp.sec, msg.header.stamp.nanosec = EPOCH_SEC, EPOCH_NSEC
        h.pub_pos.publish(msg)
        h.wait_prediction(expected_bridge_hz([]))
        assert h.node.latest_prediction().stamp_ns == EPOCH_SEC * 10**9 + EPOCH_NSEC
        assert h.spin_until(lambda: h.solver_status() is not None and {
            kv.key: kv.value for kv in h.solver_status().values}.get("layout_stamp_s") ==
            f"{EPOCH_SEC}.{EPOCH_NSEC:09d}", 5), h.solver_status()
    finally:
        h.close()


def test_the_offline_replay_keeps_layout_stamps_exact(tmp_path):
    from bridge_modal.io.bag import TOPICS, BagWriter, read_bag
    from bridge_modal.monitoring import MonitorSettings
    from bridge_modal.replay import replay
    bag = tmp_path / "in.mcap"
    with BagWriter(bag) as w:
        w.add_topic("/traffic/vehicle_positions", *TOPICS["traffic/vehicle_positions"])
        w.write("/traffic/vehicle_positions", {
            "header": {"stamp": {"sec": EPOCH_SEC, "nanosec": EPOCH_NSEC}, "frame_id": ""},
            "name": [], "position": [], "velocity": [], "effort": []}, 10**9)
    replay(bag, MonitorSettings({"bridge.spans": [20.0], "bridge.flexural_rigidity": [1e9],
                                 "bridge.mass_per_length": [1e3]}), outputs=tmp_path / "o.mcap")
    (solver,) = [st for m in read_bag(tmp_path / "o.mcap") if m.topic == "/diagnostics"
                 for st in m.message.status if st.name.endswith(": solver")]
    assert {kv.key: kv.value for kv in solver.values}["layout_stamp_s"] == \
        f"{EPOCH_SEC}.{EPOCH_NSEC:09d}"


def test_descriptors_carry_the_ranges_the_settings_enforce():
    # The range is visible to `ros2 param describe`, and a value outside it is refused with a
    # reason while the node keeps its value; the settings refuse the same value by name.
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from bridge_modal.errors import BridgeModalError
    from bridge_modal.monitoring import MonitorSettings
    h = Harness()
    try:
        (d,) = h.node.describe_parameters(["modes"])
        assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (1, 100)
        (d,) = h.node.describe_parameters(["ewma_lambda"])
        assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == \
            (0.0, 0.99)
        (d,) = h.node.describe_parameters(["max_solve_rate_hz"])
        assert d.additional_constraints == "> 0"
        client = h.tester.create_client(SetParameters, "/bridge_modal_monitor/set_parameters")
        assert client.wait_for_service(timeout_sec=10)
        future = client.call_async(SetParameters.Request(parameters=[
            Parameter("modes", value=101).to_parameter_msg()]))
        assert h.spin_until(future.done, 10)
        (result,) = future.result().results
        assert not result.successful and result.reason
        assert h.node.get_parameter("modes").value == 3
        base = {"bridge.spans": [20.0], "bridge.flexural_rigidity": [1e9],
                "bridge.mass_per_length": [1e3]}
        for name, bad in (("modes", 101), ("ewma_lambda", 1.0), ("position_tolerance_m", 11.0),
                          ("max_solve_rate_hz", 0.0)):
            with pytest.raises(BridgeModalError, match=f"^{name}: must be"):
                MonitorSettings({**base, name: bad})
    finally:
        h.close()


def test_the_one_level_vocabulary_is_diagnostic_status_own():
    # The message definition is the oracle: every level the package speaks is its byte.
    from bridge_modal.levels import Level
    assert [bytes([lv]) for lv in Level] == [DiagnosticStatus.OK, DiagnosticStatus.WARN,
                                            DiagnosticStatus.ERROR, DiagnosticStatus.STALE]
    assert [lv.name for lv in Level] == ["OK", "WARN", "ERROR", "STALE"]
    assert max(Level.WARN, Level.ERROR) is Level.ERROR


def test_the_running_monitor_declares_what_the_interface_page_says():
    # The page users read (docs/interfaces.md) is the spec: every parameter it lists for the
    # monitor is declared with that type, range and read-only flag, and nothing else is.
    import re
    from rcl_interfaces.msg import ParameterType as T
    page = (ROOT / "docs" / "interfaces.md").read_text()
    monitor = page.split("## The monitor")[1].split("## The identifier")[0]
    cells = [[c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
             for line in monitor.splitlines() if line.startswith("| `")]
    rows = [c for c in cells if len(c) == 6]
    kinds = {"double": T.PARAMETER_DOUBLE, "integer": T.PARAMETER_INTEGER,
             "string": T.PARAMETER_STRING, "bool": T.PARAMETER_BOOL,
             "double[]": T.PARAMETER_DOUBLE_ARRAY, "integer[]": T.PARAMETER_INTEGER_ARRAY,
             "string[]": T.PARAMETER_STRING_ARRAY}
    assert len(rows) >= 20
    h = Harness()
    try:
        # (rclpy declares these two itself.)
        declared = set(h.node._parameters) - {"use_sim_time", "start_type_description_service"}
        assert declared == {r[0].strip("`") for r in rows}
        for name, kind, _default, span, start_only, _text in rows:
            (d,) = h.node.describe_parameters([name.strip("`")])
            assert d.type == kinds[kind], name
            assert d.read_only == (start_only == "yes"), name
            m = re.fullmatch(r"([\[(])([-\d.e+]+), ([-\d.e+]+)\]", span)
            if m is None:
                assert span == "" and not d.integer_range and not d.floating_point_range
                continue
            r = (d.integer_range or d.floating_point_range)[0]
            assert (r.from_value, r.to_value) == pytest.approx((float(m[2]), float(m[3])))
            assert (d.additional_constraints == f"> {m[2]}") == (m[1] == "("), name
    finally:
        h.close()
