"""CI-3 through the node graph (paper Sec. IV): ``plan``, ``summary`` (with ``two_share``),
``report``, ``cli``."""
