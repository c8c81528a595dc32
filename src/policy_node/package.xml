<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>policy_node</name>
  <version>0.1.0</version>
  <description>Policy node: serves the raw controller (the LQR baseline, trained PyTorch policies as TorchScript, ONNX or SB3 zip) on the planar-quadrotor graph; training is policy_training's.</description>
  <maintainer email="dev@planar-quad.invalid">planar_quad developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Keys ending in -pip are pip-only packages (rosdep's pip installer); the workspace's venv
       installs them pinned from ros2_ws/requirements.txt. -->
  <exec_depend>planar_quad_common</exec_depend>
  <exec_depend>planar_quad_msgs</exec_depend>
  <exec_depend>quad_sim</exec_depend>
  <exec_depend>gym_sim</exec_depend>
  <!-- the command memory of ppo_filtered policies is the suppressor's smoother -->
  <exec_depend>suppressor_node</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-onnxruntime-pip</exec_depend>
  <exec_depend>python3-stable-baselines3-pip</exec_depend>
  <!-- Training (its methods, Gymnasium env, pink noise, figures) is policy_training's. -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
