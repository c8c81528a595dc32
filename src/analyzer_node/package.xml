<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>analyzer_node</name>
  <version>0.1.0</version>
  <description>Recorder node (rosbag2/MCAP), bag I/O, offline analysis, structure, replay, recovery and reports of the planar-quadrotor graph.</description>
  <maintainer email="dev@planar-quad.invalid">planar_quad developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Keys ending in -pip are pip-only packages (rosdep's pip installer); the workspace's venv
       installs them pinned from ros2_ws/requirements.txt. -->
  <exec_depend>planar_quad_common</exec_depend>
  <exec_depend>planar_quad_msgs</exec_depend>
  <exec_depend>quad_sim</exec_depend>
  <exec_depend>gym_sim</exec_depend>
  <exec_depend>policy_node</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>

  <!-- the tests check dlyap against python-control's -->
  <test_depend>python3-control-pip</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
