"""The pure core imports neither ROS nor MCAP, and does not read the wall clock."""

from __future__ import annotations

import ast
import subprocess
import sys

from conftest import ROOT

CORE = ROOT / "bridge_modal" / "core"
FORBIDDEN_MODULES = ("rclpy", "mcap", "mcap_ros2", "rosbags", "rosidl_runtime_py")


def imported_modules(path) -> list[str]:
    """Every module a source file imports (absolute names)."""
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
    return names


def test_core_sources_import_only_numpy_scipy_and_the_project():
    for path in CORE.glob("*.py"):
        for name in imported_modules(path):
            top = name.split(".")[0]
            assert top in {"numpy", "scipy", "bridge_modal", "__future__", "dataclasses",
                           "typing", "math", "fractions", "ctypes", "os", "pathlib",
                           "numbers", "functools", "operator", "sysconfig"}, \
                f"{path.name} imports {name}"
            if top == "bridge_modal":
                assert name.startswith(("bridge_modal.core", "bridge_modal.errors")), \
                    f"{path.name} imports {name}"


def test_importing_the_core_loads_no_ros_or_mcap():
    code = ("import sys, bridge_modal.core.exact, bridge_modal.core.fe, bridge_modal.core.indices;"
            f"bad = [m for m in sys.modules if m.split('.')[0] in {FORBIDDEN_MODULES!r}];"
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


def test_core_never_reads_the_clock():
    for path in CORE.glob("*.py"):
        text = path.read_text()
        for call in ("time.time(", "time.monotonic(", "datetime.now(", "perf_counter("):
            assert call not in text, f"{path.name} calls {call}"


TWIN = ROOT / "bridge_modal" / "twin"
OMA = ROOT / "bridge_modal" / "oma"


def test_twin_and_oma_import_neither_ros_nor_mcap_nor_the_layers_above_them():
    for path in list(TWIN.glob("*.py")) + list(OMA.glob("*.py")):
        for name in imported_modules(path):
            assert name.split(".")[0] not in FORBIDDEN_MODULES, f"{path.name} imports {name}"
            # The io modules that read MCAP are below them, but not for them.
            assert not name.startswith(("bridge_modal.io.bag", "bridge_modal.io.recording")), \
                f"{path.name} imports {name}"


def test_simulating_loads_no_ros_or_mcap():
    code = ("import sys; from bridge_modal import twin;"
            "r = twin.load_run(dict(bridge=dict(spans=[10.0], flexural_rigidity=1e9,"
            " mass_per_length=1e3), sensors=[dict(name='a', x=5.0)], duration_s=0.1,"
            " sample_rate_hz=100.0)); twin.simulate(r);"
            f"bad = [m for m in sys.modules if m.split('.')[0] in {FORBIDDEN_MODULES!r}];"
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_monitor_node_loads_no_statistics_or_signal_processing_until_it_needs_them():
    # scipy.stats/optimize (the alarm limits) and scipy.signal (identification) are ~50 MB of
    # resident set: a monitor without a baseline, which never uses them, must not carry them.
    code = ("import sys; import bridge_modal.ros.node, bridge_modal.replay;"
            "bad = [m for m in ('scipy.stats', 'scipy.optimize', 'scipy.signal')"
            " if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    from bridge_modal import oma
    assert callable(oma.identify) and callable(oma.excitation_profile)   # still there


def test_twin_and_oma_never_read_the_clock():
    for path in list(TWIN.glob("*.py")) + list(OMA.glob("*.py")):
        text = path.read_text()
        for call in ("time.time(", "time.monotonic(", "datetime.now(", "perf_counter("):
            assert call not in text, f"{path.name} calls {call}"


MONITORING = ROOT / "bridge_modal" / "monitoring"


def test_monitoring_imports_neither_ros_nor_mcap_nor_the_layers_above_it():
    for path in MONITORING.glob("*.py"):
        for name in imported_modules(path):
            assert name.split(".")[0] not in FORBIDDEN_MODULES, f"{path.name} imports {name}"
            assert not name.startswith(("bridge_modal.io.bag", "bridge_modal.io.recording")), \
                f"{path.name} imports {name}"
        text = path.read_text()
        for call in ("time.time(", "time.monotonic(", "datetime.now(", "perf_counter("):
            assert call not in text, f"{path.name} calls {call}"


#: The house, floor by floor: a module imports only from its own floor and the floors below.
FLOORS = (("errors", "levels", "interface"), ("core", "solver", "traffic"), ("io",),
          ("oma", "twin"), ("monitoring",),
          ("workflows", "replay", "offline_monitor", "report", "studies", "simulation"),
          ("ros",), ("cli", "__main__", "__init__"))


def test_imports_point_down_the_floors_only():
    floor = {unit: k for k, units in enumerate(FLOORS) for unit in units}
    package = ROOT / "bridge_modal"
    for path in package.rglob("*.py"):
        rel = path.relative_to(package).parts
        unit = rel[0] if len(rel) > 1 else rel[0][:-3]
        assert unit in floor, f"{'/'.join(rel)}: on no floor of FLOORS"
        for name in imported_modules(path):
            parts = name.split(".")
            if parts[0] != "bridge_modal" or len(parts) < 2:
                continue
            assert floor[parts[1]] <= floor[unit], \
                f"{'/'.join(rel)} imports {name}, a floor above it"


def test_every_pinned_dependency_is_declared_in_package_xml_and_setup_py():
    # A ROS user's rosdep reads package.xml; a pip user's tools read setup.py. Each pinned
    # requirement is in both: a rosdep key (python3-<name>, -pip for PyPI-only ones) or, with
    # no key, named in package.xml's notes; and in install_requires or the test extra.
    import ast
    import re
    import xml.etree.ElementTree as ET
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    xml_text = (root / "package.xml").read_text()
    keys = {e.text for e in ET.fromstring(xml_text) if e.tag.endswith("depend")}
    setup = ast.parse((root / "setup.py").read_text())
    declared = set()
    for node in ast.walk(setup):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            declared.add(node.value.lower())
    runtime_and_test = {"numpy", "scipy", "pyyaml", "mcap", "mcap-ros2-support", "matplotlib",
                        "tqdm", "pytest", "hypothesis", "rosbags", "koma-python",
                        "colcon-core", "colcon-ros", "mypy"}
    pinned = set()
    for name in ("requirements.txt", "requirements-nodeps.txt", "requirements-colcon.txt"):
        for line in (root / name).read_text().splitlines():
            m = re.match(r"^([A-Za-z0-9_.-]+)==", line)
            if m:
                pinned.add(m.group(1).lower())
    assert runtime_and_test <= pinned
    for dep in runtime_and_test:
        key = {"pyyaml": "python3-yaml", "colcon-core": "python3-colcon-common-extensions",
               "colcon-ros": "python3-colcon-common-extensions"}.get(dep, f"python3-{dep}")
        assert key in keys or f"{key}-pip" in keys or dep in xml_text, dep
        assert dep in declared or dep.replace("pyyaml", "PyYAML").lower() in declared, dep


def test_the_interface_page_is_generated_from_the_one_table():
    from bridge_modal import interface
    page = (ROOT / "docs" / "interfaces.md").read_text()
    assert page == interface.markdown(), "run: python -m bridge_modal.interface"


def test_no_function_in_the_package_is_longer_than_eighty_lines():
    # A function a reader cannot hold on one screen hides its steps: cut it by step.
    long = []
    for path in (ROOT / "bridge_modal").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > 80:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n})")
    assert not long, long
