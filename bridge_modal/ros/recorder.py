"""Recording what the node sees and says into one rosbag2-compatible MCAP file.

The recorder subscribes to every input and output topic with ``raw=True``, so each message is
stored as the exact CDR bytes that came over DDS (the rmw-reported length, never re-serialized),
stamped with its receive time as log time, the way ``ros2 bag record`` does. A timer flushes the
open chunk at a bounded interval: a process killed with SIGKILL loses at most that interval, and
``bridge-modal recover`` turns the cut-off file into a valid one. A clean shutdown writes the
summary and index.
"""

from __future__ import annotations

import time
from functools import partial

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, Temperature
from std_msgs.msg import Float64MultiArray

from bridge_modal.io.bag import TOPICS, BagWriter, QoS

#: Message classes of the types the project records and plays (``io/schemas.py: TYPES``).
MESSAGE_CLASSES = {
    "sensor_msgs/msg/JointState": JointState,
    "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray,
    "std_msgs/msg/Float64MultiArray": Float64MultiArray,
    "rosgraph_msgs/msg/Clock": Clock,
    "sensor_msgs/msg/Imu": Imu,
    "sensor_msgs/msg/Temperature": Temperature,
}

#: The longest a killed process can lose (s).
FLUSH_INTERVAL_S = 0.5


def qos_profile(qos: QoS) -> QoSProfile:
    """The rclpy QoS profile of a recorded QoS."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=qos.depth,
        reliability=(ReliabilityPolicy.BEST_EFFORT if qos.reliability == "best_effort"
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if qos.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE))


class Recorder:
    """Records the node's topics (resolved in its namespace and remaps) to ``path``."""

    def __init__(self, node: Node, path: str, flush_interval_s: float = FLUSH_INTERVAL_S):
        self._writer = BagWriter(path, metadata={"bridge_modal": {
            "recorded_by": node.get_fully_qualified_name()}}, overwrite=False)
        self.path = self._writer.path
        for relative, (type_name, qos) in TOPICS.items():
            topic = node.resolve_topic_name(relative)
            self._writer.add_topic(topic, type_name, qos)
            node.create_subscription(MESSAGE_CLASSES[type_name], topic,
                                     partial(self._on_message, topic), qos_profile(qos),
                                     raw=True)
        self._timer = node.create_timer(flush_interval_s, self._writer.flush)

    def _on_message(self, topic: str, data: bytes) -> None:
        self._writer.write_cdr(topic, data, time.time_ns())

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._writer.message_count

    def close(self) -> None:
        """Write the summary and close the file (idempotent)."""
        self._writer.close()
