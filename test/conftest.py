"""Shared test helpers: the anchor bridge and vehicles of shared/reference/validation-anchors.md."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bridge_modal.core.model import Bridge, Scenario, Vehicle  # noqa: E402

ANCHOR_VEHICLE = dict(wheel_mass_1=1.0e3, wheel_mass_2=1.0e3, body_mass=2.0e4,
                      body_pitch_inertia=1.0e5, suspension_stiffness_1=1.0e6,
                      suspension_stiffness_2=1.0e6, tyre_stiffness_1=3.5e6,
                      tyre_stiffness_2=3.5e6, wheelbase=5.0, cg_fraction=0.5)


def half_car(vid: str, x: float, **overrides) -> Vehicle:
    """The anchors' half-car (section 3) with wheel 1 at x, optionally modified."""
    params = dict(ANCHOR_VEHICLE)
    params.update(overrides)
    return Vehicle(id=vid, x=x, **params)


def anchor_bridge() -> Bridge:
    """30 + 40 + 30 m, EI = 1e11 N·m², m = 1e4 kg/m."""
    return Bridge((30.0, 40.0, 30.0), 1.0e11, 1.0e4)


@pytest.fixture
def bridge3() -> Bridge:
    return anchor_bridge()


@pytest.fixture
def scenario_ab() -> Scenario:
    return Scenario(anchor_bridge(), (half_car("A", 12.5), half_car("B", 47.5)))


BAG_CONFIGS = {"1_truck_two_span.mcap": "two_span_paper.yaml",
               "2_mixed_three_span.mcap": "three_span_paper.yaml",
               "3_mixed_three_span_damaged.mcap": "three_span_paper.yaml"}


@pytest.fixture(scope="session")
def offline_replays():
    """Offline replays of the bundled bags with their shipped configs, made once per run:
    {bag file name: ReplayResult}."""
    from bridge_modal.workflows.node_config import load_monitor_settings
    from bridge_modal.replay import replay
    return {bag: replay(ROOT / "bags" / bag,
                        load_monitor_settings(ROOT / "config" / cfg))
            for bag, cfg in BAG_CONFIGS.items()}


@contextlib.contextmanager
def ros_tester(name: str, domain_id: int):
    """A private rclpy context on ``domain_id`` with one node and its executor, shut down on
    exit: (node, executor)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node(name, context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        yield node, ex
    finally:
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
