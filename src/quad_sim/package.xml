<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_sim</name>
  <version>0.1.0</version>
  <description>Planar-quadrotor simulator node, its pure-numpy model/scenario/episode cores, the LQR baseline core and the in-process reference runner.</description>
  <maintainer email="dev@planar-quad.invalid">planar_quad developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Keys ending in -pip are pip-only packages (rosdep's pip installer); the workspace's venv
       installs them pinned from ros2_ws/requirements.txt. -->
  <exec_depend>planar_quad_common</exec_depend>
  <exec_depend>planar_quad_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-control-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
