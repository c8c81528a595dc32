# Description of one episode, published by quad_sim on a latched
# (transient-local) topic so that a bag is self-describing.
# Published when the episode starts (status STARTED) and again when it ends
# (status COMPLETED or ABORTED, with steps_completed and reason).

uint8 STATUS_STARTED=0
uint8 STATUS_COMPLETED=1
uint8 STATUS_ABORTED=2

# stamp = simulation time of the episode's first state.
std_msgs/Header header
# Scenario key from the scenario table (nominal_hover, heavy_payload,
# agile_pitch, payload_mismatch); a Gymnasium plant's env id.
string scenario
# Run seed; initial conditions and noise streams derive from (seed, episode).
uint32 seed
# Episode index (0-based) and the number of episodes in the run (in fleet mode:
# rollouts over all the run's seeds, so (seed, episode) pairs).
uint32 episode
uint32 n_episodes
# Steps per episode (commands per episode) and control period [s].
uint32 horizon
float64 dt
# Source-noise standard deviation in normalised thrust units, and its kind
# (none, white, ou).
float64 noise_level
string noise_kind
# Suppressor smoothing factor in (0, 1]; 1 is the unsuppressed path.
float64 beta
# Free-form condition label of the run (e.g. white, filtered) and the
# suppressor mode (command, injection, or empty when none runs).
string condition
string suppressor_mode
# Timing mode of the simulator: lockstep or realtime.
string timing_mode
# STATUS_* constant.
uint8 status
# Number of commands applied in this episode (horizon when completed).
uint32 steps_completed
# Realtime mode: control ticks at which the command answering the pending state
# had not arrived, so the previous applied command was held (always 0 in lockstep).
uint32 late_commands
# Why the episode was aborted; empty otherwise. A Gymnasium plant's completed episodes say
# how they ended: terminated, truncated (the env's time limit) or horizon.
string reason
# Initial state x_0, order as PlanarQuadState.state (zeros for a Gymnasium plant, whose
# initial observation is its step-0 Observation).
float64[6] initial_state
# Realtime mode: wall-clock control periods of this episode's ticks [s], as the simulator
# took them: 99th percentile of |period - nominal period| and the longest period (0 in lockstep).
float64 period_jitter_p99
float64 period_max
