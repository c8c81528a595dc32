<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>planar_quad_eval</name>
  <version>0.1.0</version>
  <description>Evaluation of the planar-quadrotor graph: the graph wing (process launcher, graph runs, graph workers, local and Ray backends) and the protocols (CI-1/CI-2, CI-3, the filter sweep, the head-to-head), run_suite, and the paper's numbers.</description>
  <maintainer email="dev@planar-quad.invalid">planar_quad developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>planar_quad_common</exec_depend>
  <exec_depend>analyzer_node</exec_depend>
  <exec_depend>policy_node</exec_depend>
  <!-- the head-to-head reads the training methods (policy_training.method_table, no torch) -->
  <exec_depend>policy_training</exec_depend>
  <exec_depend>quad_sim</exec_depend>
  <exec_depend>gym_sim</exec_depend>
  <exec_depend>suppressor_node</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-ray-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
