<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bridge_modal</name>
  <version>0.1.0</version>
  <description>Predicted natural frequencies of a continuous bridge under live traffic (exact
    Euler-Bernoulli bridge with half-car vehicles, complete spectra by eigenvalue counting), for
    telling real frequency changes apart from the effect of traffic.</description>
  <maintainer email="bridge-modal@example.com">bridge_modal developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- launch/monitor.launch.py only (bridge-modal stack does without them) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- From PyPI (requirements.txt pins them): mcap, mcap-ros2-support. -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-mypy</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>
  <!-- Test dependencies with no rosdep key: rosbags (an independent MCAP/CDR reader, the
       oracle of our bags) and koma-python (the OMA oracle); pinned in requirements.txt and
       requirements-nodeps.txt, installed by `make install` (pip). Likewise the two -pip keys
       above stand for mcap and mcap-ros2-support from PyPI. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
