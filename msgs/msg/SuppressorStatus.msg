# Per-step record of the input-side suppressor, published with every applied
# command. Arrays have the action dimension (2 for the planar quadrotor).

uint8 MODE_COMMAND=0     # the whole command u_pi + eta is smoothed
uint8 MODE_INJECTION=1   # only the injected perturbation eta is smoothed

# stamp and counters copied from the raw command that produced this step.
std_msgs/Header header
uint32 episode
uint32 step
uint8 mode
# Smoothing factor in (0, 1] used for this step.
float64 beta
# Raw policy command u_pi as received.
float64[] u_pi
# Injected source perturbation eta (zeros when noise is off).
float64[] eta
# u_raw = u_pi + eta.
float64[] u_raw
# Applied command u_app, as published to the plant.
float64[] u_app
# True when u_app is the configured safe command because raw commands
# stopped for longer than the watchdog timeout.
bool watchdog_active
# Raw commands refused so far (NaN/Inf or wrong length); they are never
# forwarded.
uint32 rejected_count
