# Normalised rotor-thrust command for one planar quadrotor.
# u[i] in [-1, 1]; u = 0 is the exact hover thrust of the plant. The plant maps
# u[i] linearly to thrust T_i = T_hover + u[i] * (T_max - T_hover) and clips
# u to [-1, 1] (the thrust limits). Values outside [-1, 1] are legal on the
# wire and saturate at the plant.

# stamp = simulation time of the state this command answers.
std_msgs/Header header
# Episode and step of the state this command answers (copied from the
# PlanarQuadState that produced it), so each record matches its rollout step.
uint32 episode
uint32 step
# [u_left, u_right]: rotor 0 sits at -arm_length, rotor 1 at +arm_length
# along the body x axis.
float64[2] u
