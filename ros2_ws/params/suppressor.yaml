# Parameters of the suppressor node (ros2 run suppressor_node suppressor --ros-args --params-file ...).
# beta/enabled/watchdog/safe_command apply from the next step; mode, noise and seed from the
# next episode start (so one rollout never mixes two configurations). (R) = read-only.
suppressor:
  ros__parameters:
    beta: 0.85                     # (0, 1]; 1 = unsuppressed path
    mode: command                  # command (smooth u_pi + eta) | injection (smooth only eta)
    noise_kind: none               # none | white | ou
    noise_std: 0.0                 # [0, 1e6], in command units
    noise_correlation: 0.0         # ou: per-step correlation in [0, 1)
    seed: 0                        # noise stream of (seed, episode)
    enabled: true                  # false: pass the policy command through untouched
    watchdog_timeout: 0.5          # s without a raw command before safe_command (0 = off)
    # safe_command: [0.0, 0.0]     # action_dim values; unset = zeros
    safe_command_period: 0.02      # (R) s between safe commands while the watchdog is active (>= 0.001)
    message_type: rotor_command    # (R) rotor_command | float64_multi_array | twist | fleet_command
    action_dim: 2                  # (R) command length (rotor_command 2, twist 6)
    qos_reliability: reliable      # (R) reliable | best_effort (match your stack's publisher)
    qos_depth: 100                 # (R)
    max_step_skip: 1000            # most steps a counted command may jump ahead (more is refused)
    publish_status: true
    filter_chain: ""               # YAML list of stages; "" = the paper's smoother at beta (docs/suppressor.md)
    step_period: 0.02              # (R) s per step: what tau, cutoff_hz and per-second limits refer to
    timeout_action: safe           # safe | hold | ramp (to safe_command within the chain's rate_limit, then stop)
    diagnostics_period: 1.0        # (R) s between DiagnosticArray reports on /diagnostics (0 = none)
    stamp_policy: input            # twist_stamped: input's stamp or now (time of smoothing)
