"""Recording what the node sees and says into one rosbag2-compatible MCAP file.

The recorder subscribes to every input and output topic with ``raw=True``, so each message is
stored as the exact CDR bytes that came over DDS (the rmw-reported length, never re-serialized),
stamped with its receive time as log time, the way ``ros2 bag record`` does. A timer flushes the
open chunk at a bounded interval: a process killed with SIGKILL loses at most that interval, and
``bridge-modal recover`` turns the cut-off file into a valid one. A clean shutdown writes the
summary and index.
"""

from __future__ import annotations

from functools import partial

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from rclpy.clock import Clock as SteadyClock, ClockType
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, JointState, Temperature
from std_msgs.msg import Float64MultiArray

from bridge_modal.interface import DIAGNOSTICS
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


#: Messages held while a simulated clock has not started.
MAX_EARLY = 10_000


class Recorder:
    """Records the node's topics (resolved in its namespace and remaps) to ``path``.

    A write that fails (disk full, file system gone) stops the recording, never the node:
    :attr:`failed` then says why, once in the log, and what was flushed before stays readable
    (``bridge-modal recover`` makes it an indexed file)."""

    def __init__(self, node: Node, path: str, flush_interval_s: float = FLUSH_INTERVAL_S,
                 hardware_id: str = ""):
        self.failed = ""
        self._logger = node.get_logger()
        self._clock = node.get_clock()
        # /diagnostics is global: on a graph with two bridges it carries both monitors'
        # statuses. Only this node's own (its hardware_id, its name before ": ") are recorded.
        self._diagnostics = node.resolve_topic_name(DIAGNOSTICS)
        self._own = hardware_id or node.get_fully_qualified_name()
        self._own_name = node.get_name() + ": "
        self._writer = BagWriter(path, metadata={"bridge_modal": {
            "recorded_by": node.get_fully_qualified_name()}}, overwrite=False)
        self.path = self._writer.path
        self._node = node
        # Under use_sim_time the clock reads 0 until the first /clock: what arrives before is
        # held and written at the first simulated time, so the recording's timeline does not
        # start with a jump from 1970 (bounded; the rest would be written at 0 at close).
        self._early: list[tuple[str, bytes]] = []
        self._subscriptions = []
        for relative, (type_name, qos) in TOPICS.items():
            topic = node.resolve_topic_name(relative)
            self._writer.add_topic(topic, type_name, qos)
            self._subscriptions.append(node.create_subscription(
                MESSAGE_CLASSES[type_name], topic, partial(self._on_message, topic),
                qos_profile(qos), raw=True))
        # Flushing protects against a crash: wall time, also when simulated time stands still.
        self._timer = node.create_timer(flush_interval_s, self.flush,
                                        clock=SteadyClock(clock_type=ClockType.STEADY_TIME))

    def _fail(self, exc: OSError) -> None:
        self.failed = (f"recording to {str(self.path)!r} stopped: {exc.strerror or exc}; "
                       "what was flushed before is kept (bridge-modal recover)")
        self._logger.error(self.failed)

    def _on_message(self, topic: str, data: bytes) -> None:
        if self.failed:
            return
        if topic == self._diagnostics:
            own = self._own_statuses(data)
            if own is None:
                return
            data = own
        try:
            # Log time on the node's clock: simulated time under use_sim_time, so a bag
            # recorded from a replay has the replay's timeline, not the wall clock's.
            now = self._clock.now().nanoseconds
            if now == 0 and len(self._early) < MAX_EARLY:
                self._early.append((topic, data))
                return
            for t, d in self._early:
                self._writer.write_cdr(t, d, now)
            self._early = []
            self._writer.write_cdr(topic, data, now)
        except OSError as exc:
            self._fail(exc)

    def _own_statuses(self, data: bytes) -> bytes | None:
        """The /diagnostics message with only this node's statuses (None: none of them)."""
        msg = deserialize_message(data, DiagnosticArray)
        mine = [st for st in msg.status if st.hardware_id == self._own and
                st.name.startswith(self._own_name)]
        if len(mine) == len(msg.status):
            return data
        if not mine:
            return None
        msg.status = mine
        return serialize_message(msg)

    def flush(self) -> None:
        """Push the open chunk to the file (a failure stops the recording, see above)."""
        if self.failed:
            return
        try:
            self._writer.flush()
        except OSError as exc:
            self._fail(exc)

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._writer.message_count

    def close(self) -> None:
        """Stop listening, write the summary and close the file (idempotent; after a failed
        write the file is left as it was flushed). The node goes on without the recorder."""
        for sub in self._subscriptions:
            self._node.destroy_subscription(sub)
        if self._subscriptions:
            self._node.destroy_timer(self._timer)
        self._subscriptions = []
        try:
            if not self.failed:
                for t, d in self._early:           # the clock never started
                    self._writer.write_cdr(t, d, 0)
            self._early = []
            self._writer.close()
        except OSError as exc:
            if not self.failed:
                self._fail(exc)
