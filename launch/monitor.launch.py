"""The monitoring stack for a full ROS 2 install: the identifier and the monitor, their configs
from the package share, an optional recording, a namespace.

    ros2 launch bridge_modal monitor.launch.py \
        [identifier_config:=FILE] [monitor_config:=FILE] [namespace:=NS] [record:=PATH]

Without ``launch`` (a pip-only machine), ``bridge-modal stack CONFIG… [--namespace NS]
[--record PATH]`` starts the same two processes as one supervised group.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context):
    share = get_package_share_directory("bridge_modal")
    identifier = LaunchConfiguration("identifier_config").perform(context) or \
        os.path.join(share, "config", "twin_identifier.yaml")
    monitor = LaunchConfiguration("monitor_config").perform(context) or \
        os.path.join(share, "config", "three_span_paper.yaml")
    namespace = LaunchConfiguration("namespace").perform(context)
    record = LaunchConfiguration("record").perform(context)
    monitor_params = [monitor] + ([{"record_path": record}] if record else [])
    return [
        Node(package="bridge_modal", executable="modal_identifier", namespace=namespace,
             parameters=[identifier], output="screen"),
        Node(package="bridge_modal", executable="modal_monitor", namespace=namespace,
             parameters=monitor_params, output="screen"),
    ]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("identifier_config", default_value="",
                              description="identifier params file (default: the share's "
                                          "config/twin_identifier.yaml)"),
        DeclareLaunchArgument("monitor_config", default_value="",
                              description="monitor params file (default: the share's "
                                          "config/three_span_paper.yaml)"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of both nodes"),
        DeclareLaunchArgument("record", default_value="",
                              description="MCAP file the monitor records to (empty: none)"),
        OpaqueFunction(function=_nodes),
    ])
