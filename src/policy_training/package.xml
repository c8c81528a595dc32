<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>policy_training</name>
  <version>0.1.0</version>
  <description>Training of the planar-quadrotor policies the policy node serves: the head-to-head's training methods (PPO, CAPS, Grad-CAPS, gSDE, SAC, pink noise, PPO behind the smoother), their Gymnasium env, SB3 training, TorchScript export, offline evaluation. Not needed to run the graph.</description>
  <maintainer email="dev@planar-quad.invalid">planar_quad developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Keys ending in -pip are pip-only packages (rosdep's pip installer); the workspace's venv
       installs them pinned from ros2_ws/requirements.txt. -->
  <exec_depend>planar_quad_common</exec_depend>
  <exec_depend>quad_sim</exec_depend>
  <exec_depend>gym_sim</exec_depend>
  <exec_depend>suppressor_node</exec_depend>
  <exec_depend>policy_node</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-gymnasium-pip</exec_depend>
  <exec_depend>python3-stable-baselines3-pip</exec_depend>
  <!-- sac_pink's exploration noise -->
  <exec_depend>python3-pink-noise-rl-pip</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- train_methods --backend ray -->
  <exec_depend>python3-ray-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
