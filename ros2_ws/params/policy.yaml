# Parameters of the policy node (ros2 run policy_node policy --ros-args --params-file ...).
policy:
  ros__parameters:
    policy: lqr                    # (R) raw controller
    scenario: nominal_hover        # (R) scenario whose design model the controller is built for
    lqr_q: [10.0, 10.0, 1.0, 1.0, 1.0, 0.1]   # (R) state weights [x, z, theta, vx, vz, omega]
    lqr_r: [1.0, 1.0]                          # (R) input weights
    fleet: false                               # (R) fleet mode: quad/fleet/state -> quad/fleet/cmd_raw, one batched call
    # A policy file (policy: torchscript, onnx or sb3) and its observation/action spec
    # (docs/model.md "The raw controllers"); unset = identity.
    # policy_file: /path/to/policy.onnx
    policy_file_trusted: false                 # (R) sb3: true runs SB3's loader, and so any code in the .zip
    obs_fields: [x, z, theta, vx, vz, omega]   # (R) state fields the network sees, in its order
    obs_command_beta: 0.0                      # (R) > 0: a ppo_filtered policy, which also sees its smoothed commands
    # obs_offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # (R) subtracted, one per obs_fields entry
    # obs_scale: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]    # (R) then multiplied, one per entry
    # act_scale: [1.0, 1.0]                        # (R) multiplies the network's outputs
    # act_offset: [0.0, 0.0]                       # (R) then added
    # act_low: [-1.0, -1.0]                        # (R) command clip, with act_high
    # act_high: [1.0, 1.0]
