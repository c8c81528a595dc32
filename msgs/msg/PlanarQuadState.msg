# State of one planar quadrotor at one control step, published by quad_sim.
# Units SI. The state vector is stored in the fixed order given by the IDX_*
# constants: [x, z, theta, vx, vz, omega].

# Indices into `state`.
uint8 IDX_X=0       # horizontal position [m], positive to the right
uint8 IDX_Z=1       # height [m], positive up; 0 is the hover set point
uint8 IDX_THETA=2   # pitch angle [rad], counter-clockwise positive
uint8 IDX_VX=3      # horizontal velocity [m/s]
uint8 IDX_VZ=4      # vertical velocity [m/s]
uint8 IDX_OMEGA=5   # pitch rate [rad/s]

# Reserved episode number of the start-up handshake: before the first episode the
# simulator repeats a state with this episode (step 0) until a command answering it
# comes back through the whole control chain. Analyses skip it.
uint32 HANDSHAKE_EPISODE=4294967295

# stamp = simulation time of this state; frame_id = scenario name.
std_msgs/Header header
# Episode index within the run (0-based), and the step index within the
# episode: state k is x_k, the state the command for step k answers.
uint32 episode
uint32 step
# True for the last state of an episode (step == horizon, or the state at
# which the episode was aborted). No command is expected for it.
bool terminal
# [x, z, theta, vx, vz, omega], see the IDX_* constants.
float64[6] state
