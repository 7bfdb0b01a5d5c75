"""bridge_modal: an ament_python package that also installs with plain pip.

The Wittrick–Williams counting kernel is a small C file loaded through ctypes; if it cannot be
compiled the package still works on its numpy path (same results, slower).
"""

from glob import glob
from pathlib import Path

from setuptools import Extension, find_packages, setup

PACKAGE = "bridge_modal"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="Natural frequencies of a continuous bridge under traffic, exact and complete",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    ext_modules=[Extension(f"{PACKAGE}.core._wwkernel", [f"{PACKAGE}/core/_wwkernel.c"],
                           extra_compile_args=["-O3"], libraries=["m"], optional=True),
                 Extension(f"{PACKAGE}.twin._vbikernel", [f"{PACKAGE}/twin/_vbikernel.c"],
                           extra_compile_args=["-O3"], libraries=["m"], optional=True)],
    package_data={f"{PACKAGE}.core": ["_wwkernel.c"], f"{PACKAGE}.twin": ["_vbikernel.c"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/examples", glob("examples/*.yaml")),
        (f"share/{PACKAGE}/examples/twin", glob("examples/twin/*.yaml")),
        (f"share/{PACKAGE}/msg_schemas", ["msg_schemas/type_hashes.json"]),
        *[(f"share/{PACKAGE}/{d}", glob(f"{d}/*.msg"))
          for d in sorted({str(Path(p).parent) for p in glob("msg_schemas/*/msg/*.msg")})],
    ],
    # Pinned in requirements.txt; rclpy and the message packages come from ROS (or its wheels).
    install_requires=["numpy", "scipy", "PyYAML", "mcap", "mcap-ros2-support", "matplotlib",
                      "tqdm"],
    # What the tests need beyond that (pinned in requirements*.txt; rosdep keys or notes in
    # package.xml).
    extras_require={"test": ["pytest", "hypothesis", "rosbags", "koma-python", "colcon-core",
                             "colcon-ros", "mypy"]},
    zip_safe=False,
    maintainer="bridge_modal developers",
    maintainer_email="bridge-modal@example.com",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            "bridge-modal = bridge_modal.cli:main",
            "modal_monitor = bridge_modal.ros.node:main",
            "managed_monitor = bridge_modal.ros.managed:main",
            "modal_identifier = bridge_modal.ros.identifier:main",
        ],
    },
)
