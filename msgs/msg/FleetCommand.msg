# Commands for a fleet, one vector per slot: for the quadrotor (FleetState) the normalised rotor
# thrusts, u[2*i : 2*i + 2] = [u_left, u_right] of slot i with the meaning of RotorCommand.u; for a
# Gymnasium plant (FleetObservation) the env's act_dim values per slot, u[d*i : d*i + d].

# stamp, batch, step, seed and episode are copied from the FleetState answered.
std_msgs/Header header
uint32 batch
uint32 step
uint32[] seed
uint32[] episode
# len(seed) * action dimension values (2 for the quadrotor), slot-major.
float64[] u
