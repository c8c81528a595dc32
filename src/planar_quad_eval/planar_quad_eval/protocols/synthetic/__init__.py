"""CI-1 and CI-2 on the synthetic families (paper Sec. III): ``family``, ``plan``, ``summary``,
``report``, ``cli``."""
