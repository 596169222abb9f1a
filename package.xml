<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fourbar_rig</name>
  <version>0.1.0</version>
  <description>Virtual test rig of a flexible four-bar linkage (Wang 1984): kineto-elastodynamic
    simulation, real-time rig node, MCAP recorder and objective comparison of measured against
    simulated traces.</description>
  <maintainer email="fourbar-rig@example.com">fourbar_rig developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <build_depend>python3-dev</build_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <!-- mcap, mcap-ros2-support, rosbags and foxglove-sdk (the live view) have no rosdep keys:
       pip (see requirements.txt) -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-websockets</test_depend>
  <test_depend>python3-mypy</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
