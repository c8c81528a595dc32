"""policy_node: serves a raw controller (the LQR baseline; trained policies later) on the graph."""
