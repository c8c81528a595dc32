"""How one graph run executes, no rclpy: ``launcher`` (node processes in their own ROS domain),
``spec`` (what a run is: its nodes and its result), ``run`` (one supervised graph run into a
bag), ``worker`` (node processes kept from run to run), ``tasks`` (a run retried and checked
against the in-process reference), ``backends`` (local or Ray), ``contracts`` (plan, backend,
row) and ``execute`` (every run of a plan on a backend)."""
