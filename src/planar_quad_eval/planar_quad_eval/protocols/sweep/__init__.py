"""The filter sweep through the node graph: ``plan``, ``summary``, ``report``, ``cli``."""
