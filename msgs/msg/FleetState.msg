# States of a fleet: several independent rollouts advanced in lockstep in one message.
# Slot i is the rollout (seed[i], episode[i]); its state is state[6*i : 6*i + 6] in the
# order of PlanarQuadState ([x, z, theta, vx, vz, omega]). A fleet carries many Monte
# Carlo rollouts per message so the graph's per-message cost is paid once per step,
# not once per vehicle; single-vehicle stacks use PlanarQuadState instead.

# batch of HANDSHAKE_BATCH: the simulator's start-up probe of the command chain.
uint32 HANDSHAKE_BATCH=4294967295

# stamp = simulation time of this step (the same for every slot).
std_msgs/Header header
# Index of this batch of rollouts within the run (batches follow each other).
uint32 batch
# Step k of every slot: the state before the k-th command.
uint32 step
# true on the last state of the batch (step = horizon); it needs no command.
bool terminal
# Rollout identity of each slot: run seed and episode index.
uint32[] seed
uint32[] episode
# false once a slot's rollout has ended early (aborted; see its EpisodeInfo): its state
# is frozen and its command is ignored.
bool[] active
# len(seed) * 6 values, slot-major.
float64[] state
