# Observation of a Gymnasium plant at one control step, published by gym_sim (one rollout per
# message; FleetObservation carries many). Arrays have the env's observation dimension, in the
# env's own order and units, as float64 (a float32 env's values exactly).

# Reserved episode number of the start-up handshake (as PlanarQuadState.HANDSHAKE_EPISODE):
# the probe's observation is the reset observation of episode 0; analyses skip it.
uint32 HANDSHAKE_EPISODE=4294967295

# Why the rollout ended, in `end` (END_NONE while it runs).
uint8 END_NONE=0
uint8 END_TERMINATED=1   # the env's terminated flag (a terminal state of the task)
uint8 END_TRUNCATED=2    # the env's truncated flag (its own time limit)
uint8 END_HORIZON=3      # the run's horizon parameter was reached first
uint8 END_ABORTED=4      # refused command, non-finite observation or reward, timeout (EpisodeInfo.reason)

# stamp = simulation time of this observation; frame_id = env id.
std_msgs/Header header
# Episode index within the run and step index within the episode: observation k is o_k, the
# one the command for step k answers.
uint32 episode
uint32 step
# True for the last observation of an episode; no command is expected for it.
bool terminal
# END_* constant (non-zero exactly when terminal).
uint8 end
# The env's reward for the step that led to this observation (0 at step 0).
float64 reward
# What the policy sees: the env's observation plus the sensor noise.
float64[] observation
# The env's observation before the sensor noise, and the noise drawn for it (seeded per
# (seed, episode)); both empty when the simulator's obs_noise_std is 0 (then observation is it).
float64[] true_observation
float64[] sensor_noise
