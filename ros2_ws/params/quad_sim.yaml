# Parameters of the quad_sim simulator node (ros2 run quad_sim sim --ros-args --params-file ...).
# Read-only ones (R) can be set here or on the command line, not changed at runtime.
quad_sim:
  ros__parameters:
    scenario: nominal_hover        # (R) nominal_hover | heavy_payload | agile_pitch | payload_mismatch (or NH/HP/AP/PM)
    seed: 0                        # (R) initial states and noise derive from (seed, episode)
    n_episodes: 48                 # (R) rollouts in the run
    first_episode: 0               # (R) index of the first episode
    fleet_size: 0                  # (R) 0: one vehicle per message; N: fleet mode, N rollouts per FleetState (lockstep)
    # seeds: [0, 1, 2]              # (R) fleet mode: run seeds (unset: [seed]); rollouts are every (seed, episode)
    horizon: 80                    # (R) commands per episode
    timing_mode: lockstep          # (R) lockstep | realtime
    cmd_timeout: 1.0               # s without the expected command before the episode is aborted
    startup_timeout: 30.0          # s to wait for peers, then exit 1
    startup_settle: 0.2            # s after peers are matched, before the first state
    wait_for_subscribers: 1        # state subscribers needed before starting (policy, recorder, ...)
    wait_for_command_publishers: 1 # command publishers needed before starting
    state_limit: 100.0             # abort when any |state component| exceeds this (0 disables)
    realtime_factor: 1.0           # (R) realtime mode: wall-clock speed-up of the control timer
    publish_clock: true            # publish /clock with the simulation time
    ack_timeout: 3.0               # s in all for reliable readers to acknowledge the last messages
    deadline_margin: 0.0           # (R) realtime mode: longest active wait before each tick, s (follows the measured wake-up latency; 0 = sleep to it)
    sched_priority: 0              # (R) realtime mode: SCHED_FIFO priority 1-99 (needs CAP_SYS_NICE); 0 = normal
    # labels copied into EpisodeInfo, so a bag describes its run
    condition: ""
    noise_level: 0.0
    noise_kind: none               # none | white | ou
    beta: 1.0                      # (0, 1]
    suppressor_mode: ""            # "" | command | injection
