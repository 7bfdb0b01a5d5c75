"""Playing a bag onto the ROS graph with its original timing, as ``ros2 bag play`` would.

Each topic is published with the QoS its recorded publisher offered (so the transient-local
vehicle parameters stay latched for late subscribers), as the recorded CDR bytes (no
re-serialization). Timing follows the log times, scaled by ``rate``; ``loop`` starts over;
``clock`` also publishes the bag time on ``/clock`` (rosgraph_msgs/Clock) before each message
and at least every 0.1 s of bag time, for nodes with ``use_sim_time``.
"""

from __future__ import annotations

import time
from typing import Callable, Sequence

import rclpy
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock

from bridge_modal.errors import BridgeModalError
from bridge_modal.io.bag import BagMessage, QoS, read_bag
from bridge_modal.ros.recorder import MESSAGE_CLASSES, qos_profile

CLOCK_PERIOD_S = 0.1


def _clock_message(t_ns: int) -> Clock:
    """The /clock message of bag time ``t_ns`` (ns since the epoch)."""
    return Clock(clock=Time(sec=int(t_ns // 10**9), nanosec=int(t_ns % 10**9)))


class Player:
    """Publishes the messages of a bag (``topics``: only these; default all)."""

    def __init__(self, node: Node, path: str, topics: Sequence[str] | None = None,
                 clock: bool = False, damaged: list[str] | None = None):
        self.node = node
        # ``damaged``: corrupted chunks are skipped and described there (as replay and report
        # do), instead of refusing the whole bag.
        msgs = [m for m in read_bag(path, decode=False, damaged=damaged)
                if not topics or m.topic in topics]
        unknown = sorted({m.type_name for m in msgs} - set(MESSAGE_CLASSES))
        if unknown:
            raise BridgeModalError(f"replay --publish: message type {unknown[0]!r} cannot be "
                                   "published (not one of the project's types)")
        if not msgs:
            raise BridgeModalError(f"replay --publish: no messages to play in {path!r}")
        self.messages: list[BagMessage] = msgs
        self._publishers: dict[str, Publisher] = {}
        for m in msgs:
            if m.topic not in self._publishers:
                self._publishers[m.topic] = node.create_publisher(
                    MESSAGE_CLASSES[m.type_name], m.topic, qos_profile(m.qos))
        self._clock = node.create_publisher(Clock, "/clock", qos_profile(QoS())) \
            if clock else None

    def wait_for_subscribers(self, timeout_s: float) -> bool:
        """Wait until every topic has a subscriber (or the timeout, s, passes)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in self._publishers.values()):
                return True
            time.sleep(0.05)
        return False

    def drain(self, timeout_s: float = 2.0) -> bool:
        """Wait (at most ``timeout_s``, s) until every reliable subscriber acknowledged what was
        published; True when all did. Without it the last messages of a play can die with the
        process before DDS delivered them. Best-effort topics count as acknowledged."""
        deadline = time.monotonic() + timeout_s
        publishers = list(self._publishers.values()) + ([self._clock] if self._clock else [])
        for pub in publishers:
            left = max(deadline - time.monotonic(), 0.0)
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                return False
        return True

    def play(self, rate: float = 1.0, loop: bool = False,
             on_progress: Callable[[int], None] | None = None,
             stop: Callable[[], bool] = lambda: False) -> int:
        """Publish every message at its time (scaled by ``rate``); returns how many."""
        if not rate > 0:
            raise BridgeModalError(f"replay --rate: must be > 0, got {rate!r}")
        sent = 0
        while True:
            t0_bag = self.messages[0].log_time_ns
            t0_wall = time.monotonic()
            next_clock = t0_bag
            for m in self.messages:
                due = t0_wall + (m.log_time_ns - t0_bag) * 1e-9 / rate
                while True:
                    now = time.monotonic()
                    if self._clock is not None:
                        bag_now = t0_bag + int((now - t0_wall) * rate * 1e9)
                        if bag_now >= next_clock:
                            self._clock.publish(_clock_message(min(bag_now, m.log_time_ns)))
                            next_clock = bag_now + int(CLOCK_PERIOD_S * 1e9)
                    if now >= due or stop():
                        break
                    time.sleep(min(due - now, CLOCK_PERIOD_S / rate, 0.05))
                if stop() or not rclpy.ok(context=self.node.context):
                    return sent
                if self._clock is not None:
                    self._clock.publish(_clock_message(m.log_time_ns))
                self._publishers[m.topic].publish(m.data)
                sent += 1
                if on_progress:
                    on_progress(1)
            if not loop:
                return sent
