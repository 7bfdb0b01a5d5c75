"""``ros2 run bridge_modal modal_monitor`` emulated faithfully, without ros2cli: install the
package into a prefix the way colcon does (setup.py install honouring setup.cfg, so scripts go
to lib/bridge_modal), resolve the executable with ament_index_python exactly as ros2run does,
start it as a subprocess, exchange messages with it over DDS, stop it with a signal."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from conftest import ANCHOR_VEHICLE, ROOT  # noqa: E402

DOMAIN = int(os.environ.get("ROS_DOMAIN_ID", "42"))


@pytest.fixture(scope="module")
def prefix(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("colcon")
    install = tmp / "install"
    subprocess.run([sys.executable, "setup.py", "--quiet", "build", "--build-base",
                    str(tmp / "build"), "install", "--prefix", str(install),
                    "--single-version-externally-managed", "--record", str(tmp / "record.txt")],
                   cwd=ROOT, check=True, capture_output=True, text=True, timeout=300)
    return install


def resolve_like_ros2run(package: str, executable: str) -> Path:
    """What ``ros2 run`` does: the package prefix from the ament index, then exactly one
    executable of that name in <prefix>/lib/<package>."""
    from ament_index_python.packages import get_package_prefix
    lib = Path(get_package_prefix(package)) / "lib" / package
    found = [p for p in lib.iterdir() if p.name == executable and os.access(p, os.X_OK)]
    assert len(found) == 1, found
    return found[0]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_ros2_run(prefix, monkeypatch, sig, tmp_path):
    site = next((prefix / "lib").glob("python3*/site-packages"))
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    exe = resolve_like_ros2run("bridge_modal", "modal_monitor")
    assert exe.parent == prefix / "lib" / "bridge_modal"
    env = dict(os.environ, PYTHONPATH=str(site), ROS_DOMAIN_ID=str(DOMAIN))
    config = prefix / "share" / "bridge_modal" / "config" / "three_span_paper.yaml"
    assert config.exists()
    # Started from elsewhere than the source tree, with the installed config: its relative
    # vehicle_classes_file is found beside the config (in the installed share).
    proc = subprocess.Popen([str(exe), "--ros-args", "--params-file", str(config)],
                            cwd=tmp_path, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = drive_and_stop(proc, sig)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    # One line at start says what it listens to and publishes.
    said = [line for line in (out + err).splitlines() if "listening to" in line]
    assert len(said) == 1 and "/traffic/vehicle_positions" in said[0] and \
        "/modal/predicted_frequencies" in said[0]


def drive_and_stop(proc: subprocess.Popen, sig, ns: str = "") -> tuple[str, str]:
    """Send a truck to the monitor ``proc`` (in namespace ``ns``) until it publishes a
    prediction of five ascending frequencies, then send ``sig``; its (stdout, stderr)."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    node = rclpy.create_node("ros2_run_tester", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got: list[list[float]] = []
    prefix = f"{ns}/" if ns else ""
    node.create_subscription(Float64MultiArray, f"{prefix}modal/predicted_frequencies",
                             lambda m: got.append(list(m.data)), 10)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub_par = node.create_publisher(DiagnosticArray, f"{prefix}traffic/vehicle_parameters", qos)
    pub_pos = node.create_publisher(JointState, f"{prefix}traffic/vehicle_positions", 10)
    try:
        pub_par.publish(DiagnosticArray(status=[DiagnosticStatus(name="truck", values=[
            KeyValue(key=k, value=repr(v)) for k, v in ANCHOR_VEHICLE.items()])]))
        deadline = time.monotonic() + 30.0
        while not got and time.monotonic() < deadline and proc.poll() is None:
            pub_pos.publish(JointState(name=["truck", "car-1"], position=[10.0, 50.0]))
            ex.spin_once(timeout_sec=0.2)
        assert got, proc.stderr.read() if proc.poll() is not None else "no prediction"
        assert len(got[-1]) == 5 and np.all(np.diff(got[-1]) > 0)
        proc.send_signal(sig)
        return proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()


def test_invalid_parameters_exit_non_zero(prefix, tmp_path, monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    exe = resolve_like_ros2run("bridge_modal", "modal_monitor")
    site = next((prefix / "lib").glob("python3*/site-packages"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("bridge_modal_monitor:\n  ros__parameters:\n    bridge:\n"
                   "      spans: [20.0, -3.0]\n      flexural_rigidity: [1.0e+11]\n"
                   "      mass_per_length: [1.0e+4]\n")
    r = subprocess.run([str(exe), "--ros-args", "--params-file", str(bad)], cwd=ROOT,
                       env=dict(os.environ, PYTHONPATH=str(site), ROS_DOMAIN_ID=str(DOMAIN)),
                       capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert r.returncode == 1
    assert "bridge.spans[1]: must be > 0, got -3.0" in r.stderr
    assert "Traceback" not in r.stderr


def test_a_missing_classes_file_names_the_parameter_the_value_and_the_paths_tried(
        prefix, tmp_path, monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    exe = resolve_like_ros2run("bridge_modal", "modal_monitor")
    site = next((prefix / "lib").glob("python3*/site-packages"))
    cfg = tmp_path / "node.yaml"
    cfg.write_text("bridge_modal_monitor:\n  ros__parameters:\n    bridge:\n"
                   "      spans: [20.0]\n      flexural_rigidity: [1.0e+11]\n"
                   "      mass_per_length: [1.0e+4]\n"
                   "    vehicle_classes_file: nowhere/classes.yaml\n")
    r = subprocess.run([str(exe), "--ros-args", "--params-file", str(cfg)], cwd=tmp_path,
                       env=dict(os.environ, PYTHONPATH=str(site), ROS_DOMAIN_ID=str(DOMAIN)),
                       capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "vehicle_classes_file: 'nowhere/classes.yaml': no such file (tried" in r.stderr
    assert str(tmp_path / "nowhere" / "classes.yaml") in r.stderr


def test_package_paths_resolve_in_the_source_tree_and_name_what_was_tried(tmp_path):
    from bridge_modal.errors import BridgeModalError
    from bridge_modal.io.paths import resolve_file
    got = resolve_file("package://bridge_modal/config/vehicle_classes.yaml", "p")
    assert Path(got).read_bytes() == (ROOT / "config" / "vehicle_classes.yaml").read_bytes()
    # Relative: beside a config file's folder's parent too (config/x.yaml from anywhere).
    assert Path(resolve_file("config/vehicle_classes.yaml", "p", [ROOT / "config"])) \
        .samefile(ROOT / "config" / "vehicle_classes.yaml")
    with pytest.raises(BridgeModalError, match="p: 'package://bridge_modal/nope.yaml': no "
                                               "such file"):
        resolve_file("package://bridge_modal/nope.yaml", "p")
    with pytest.raises(BridgeModalError, match="only package://bridge_modal"):
        resolve_file("package://other/x.yaml", "p")


def _node_env():
    return dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN))


def test_help_prints_usage_and_starts_nothing():
    for exe in ("modal_monitor", "managed_monitor", "modal_identifier"):
        r = subprocess.run([str(Path(sys.executable).parent / exe), "--help"],
                           capture_output=True, text=True, timeout=60, env=_node_env())
        assert r.returncode == 0 and "usage:" in r.stdout and "parameters:" in r.stdout
        assert "window_s" in r.stdout if exe == "modal_identifier" else "modes" in r.stdout


def test_namespaced_node_gets_its_parameters_and_warns_of_a_misspelt_one():
    """The shipped params files are keyed /**: a node pushed into a namespace still gets them;
    a parameter it does not declare is named in a warning."""
    proc = subprocess.Popen([str(Path(sys.executable).parent / "modal_monitor"), "--ros-args",
                             "--params-file", str(ROOT / "config" / "three_span_paper.yaml"),
                             "-r", "__ns:=/bridge_a", "-p", "mdoes:=3"],
                            cwd=ROOT, env=_node_env(), stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, err = drive_and_stop(proc, signal.SIGINT, ns="/bridge_a")
    assert proc.returncode == 0, err
    assert "parameter 'mdoes' is not one of this node's" in err


def test_a_signal_while_the_node_is_being_built_stops_it_cleanly(monkeypatch):
    # The stack forwards SIGINT to a monitor that may still be starting (slow under load):
    # the signal lands inside the node's construction. Exit 0, no traceback from rclpy.
    import signal as sig
    from bridge_modal.ros import runner
    made = []

    def make_node():
        os.kill(os.getpid(), sig.SIGINT)          # handled at once: only the flag is set
        time.sleep(0.05)
        node = rclpy.create_node("signalled_while_starting")
        made.append(node)
        return node
    assert runner.run_node("signalled", make_node, ["signalled"]) == 0
    assert made and not rclpy.ok()


COLCON = Path(sys.executable).parent.parent / "colcon"     # .venv/colcon (make install)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    """The package built by real colcon (from PyPI, requirements-colcon.txt) in a fresh
    workspace: src/bridge_modal is a copy of this tree's sources."""
    import shutil
    if not (COLCON / "colcon_core").is_dir():
        pytest.skip(f"colcon is not installed at {COLCON} (make install puts it there)")
    ws = tmp_path_factory.mktemp("ws")
    skip = {".venv", ".git", "out", "build", "log", "install", "bridge_modal.egg-info",
            "__pycache__", ".pytest_cache", ".hypothesis"}
    shutil.copytree(ROOT, ws / "src" / "bridge_modal", ignore=lambda d, names: [
        n for n in names if n in skip or n.endswith(".so")])
    env = dict(os.environ, PYTHONPATH=str(COLCON))
    r = subprocess.run([sys.executable, "-m", "colcon", "build", "--event-handlers",
                        "console_direct-"], cwd=ws, env=env, capture_output=True, text=True,
                       timeout=900, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stdout + r.stderr
    return ws / "install" / "bridge_modal"


def test_a_colcon_workspace_install_runs_from_anywhere(workspace, tmp_path, monkeypatch):
    # As a ROS user has it after `colcon build` and `source install/setup.bash`: the package
    # found through the ament index, the node started from another folder with the installed
    # config, the CLI in lib/bridge_modal run on an installed example.
    site = next((workspace / "lib").glob("python3*/site-packages"))
    # Both C kernels built and installed (the solver's and the twin's).
    assert len(list((site / "bridge_modal" / "core").glob("_wwkernel*.so"))) == 1
    assert len(list((site / "bridge_modal" / "twin").glob("_vbikernel*.so"))) == 1
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(workspace))
    env = dict(os.environ, PYTHONPATH=str(site), ROS_DOMAIN_ID=str(DOMAIN))
    where = subprocess.run([sys.executable, "-c", "import bridge_modal; "
                            "print(bridge_modal.__file__)"], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=60)
    assert Path(where.stdout.strip()).is_relative_to(site), where.stdout
    exe = resolve_like_ros2run("bridge_modal", "modal_monitor")
    assert exe.parent == workspace / "lib" / "bridge_modal"
    config = workspace / "share" / "bridge_modal" / "config" / "three_span_paper.yaml"
    proc = subprocess.Popen([str(exe), "--ros-args", "--params-file", str(config)],
                            cwd=tmp_path, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = drive_and_stop(proc, signal.SIGTERM)
    assert proc.returncode == 0 and "Traceback" not in err, err
    # The installed CLI on the installed example answers as the source tree's does.
    cli = workspace / "lib" / "bridge_modal" / "bridge-modal"
    example = workspace / "share" / "bridge_modal" / "examples" / "three_span_paper.yaml"
    installed = subprocess.run([str(cli), "solve", str(example), "--json"], cwd=tmp_path,
                               env=env, capture_output=True, text=True, timeout=120)
    assert installed.returncode == 0, installed.stderr
    source = subprocess.run([str(Path(sys.executable).parent / "bridge-modal"), "solve",
                             str(ROOT / "examples" / "three_span_paper.yaml"), "--json"],
                            capture_output=True, text=True, timeout=120)
    import json
    a, b = ([m["frequency_hz"] for m in json.loads(r.stdout)["modes"]]
            for r in (installed, source))
    assert a == b and len(a) >= 3
