# Command of any dimension for one rollout: what a policy sends a Gymnasium plant (gym_sim), and
# what the suppressor answers with. u has the env's action dimension, in the env's own units;
# the plant clips it to its action space (values outside it are legal on the wire).

# stamp = simulation time of the observation this command answers.
std_msgs/Header header
# Episode and step of the observation answered (copied from it).
uint32 episode
uint32 step
float64[] u
