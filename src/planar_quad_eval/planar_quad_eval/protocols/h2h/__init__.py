"""The head-to-head against training-time smoothing: ``plan``, ``summary``, ``report``, ``cli``."""
