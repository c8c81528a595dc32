"""quad_sim: planar-quadrotor model, scenario table, simulator core and node."""
