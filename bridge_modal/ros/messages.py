"""The ROS side of the project's plain status dicts (``monitoring.diagnostics_report``,
``io.identified.identified_statuses``): one conversion for the nodes and the tests."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.parameter import Parameter

#: The ROS type of each kind of parameter in the interface table (``bridge_modal.interface``).
PARAMETER_TYPES = {"double": Parameter.Type.DOUBLE, "integer": Parameter.Type.INTEGER,
                   "string": Parameter.Type.STRING, "bool": Parameter.Type.BOOL,
                   "double[]": Parameter.Type.DOUBLE_ARRAY,
                   "integer[]": Parameter.Type.INTEGER_ARRAY,
                   "string[]": Parameter.Type.STRING_ARRAY}


def status_message(st: dict) -> DiagnosticStatus:
    """A ``diagnostic_msgs/DiagnosticStatus`` from a dict with its fields (``level`` an int,
    ``values`` a list of ``{"key", "value"}``)."""
    return DiagnosticStatus(level=bytes([st["level"]]), name=st["name"], message=st["message"],
                            hardware_id=st["hardware_id"],
                            values=[KeyValue(key=kv["key"], value=kv["value"])
                                    for kv in st["values"]])
