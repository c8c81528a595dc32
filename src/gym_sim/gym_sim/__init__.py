"""Any Gymnasium env (Box spaces) as a plant of the graph."""
