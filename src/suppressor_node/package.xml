<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>suppressor_node</name>
  <version>0.1.0</version>
  <description>Input-side variance suppressor: noise injection and the first-order beta-smoother on the command topic, for this graph or any robot stack.</description>
  <maintainer email="dev@planar-quad.invalid">planar_quad developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>planar_quad_common</exec_depend>
  <exec_depend>planar_quad_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <!-- suppressor_node.gym_wrapper only (the node does not import it) -->
  <test_depend>python3-gymnasium-pip</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
