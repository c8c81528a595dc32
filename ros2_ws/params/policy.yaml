# Parameters of the policy node (ros2 run policy_node policy --ros-args --params-file ...).
policy:
  ros__parameters:
    policy: lqr                    # (R) raw controller
    scenario: nominal_hover        # (R) scenario whose design model the controller is built for
    lqr_q: [10.0, 10.0, 1.0, 1.0, 1.0, 0.1]   # (R) state weights [x, z, theta, vx, vz, omega]
    lqr_r: [1.0, 1.0]                          # (R) input weights
    fleet: false                               # (R) fleet mode: quad/fleet/state -> quad/fleet/cmd_raw, one batched call
