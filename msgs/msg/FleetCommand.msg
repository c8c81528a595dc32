# Normalised rotor-thrust commands for a fleet (see FleetState), one pair per slot:
# u[2*i : 2*i + 2] = [u_left, u_right] of slot i, with the meaning of RotorCommand.u.

# stamp, batch, step, seed and episode are copied from the FleetState answered.
std_msgs/Header header
uint32 batch
uint32 step
uint32[] seed
uint32[] episode
# len(seed) * 2 values, slot-major.
float64[] u
