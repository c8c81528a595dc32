"""suppressor_node: input-side noise injection and the beta-smoother between policy and plant."""
