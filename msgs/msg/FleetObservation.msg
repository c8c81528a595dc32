# Observations of a fleet of Gymnasium rollouts advanced in lockstep in one message (gym_sim's
# fleet mode). Slot i is the rollout (seed[i], episode[i]); its observation is
# observation[obs_dim*i : obs_dim*i + obs_dim], with the meaning of Observation. The commands come
# back as FleetCommand with act_dim values per slot.

# batch of HANDSHAKE_BATCH: the simulator's start-up probe of the command chain.
uint32 HANDSHAKE_BATCH=4294967295

# stamp = simulation time of this step (the same for every slot); frame_id = env id.
std_msgs/Header header
# Index of this batch of rollouts within the run, and step k of every slot.
uint32 batch
uint32 step
# true on the last message of the batch (every slot has ended); it needs no command.
bool terminal
# Values per slot in observation, true_observation and sensor_noise.
uint32 obs_dim
uint32[] seed
uint32[] episode
# false once a slot's rollout has ended (its end says why): its observation is frozen and its
# command ignored.
bool[] active
# Per slot: Observation.END_* (END_NONE while active), and the reward of the step that led here.
uint8[] end
float64[] reward
# len(seed) * obs_dim values each, slot-major; true_observation and sensor_noise empty when the
# simulator's obs_noise_std is 0.
float64[] observation
float64[] true_observation
float64[] sensor_noise
