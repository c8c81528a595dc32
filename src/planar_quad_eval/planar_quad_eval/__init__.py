"""planar_quad_eval: the evaluation built on the graph, no rclpy.

Two wings: ``graph`` (how one graph run executes: the launcher, a run's spec, the run, the graph
workers, the backends, the executor) and ``protocols`` (one folder per protocol, each with the
same rooms: ``plan``, ``summary``, ``report``, ``cli``). Above both, ``suite`` (``run_suite``,
iterating the protocols); beside them ``paper`` (every number the paper reports) and
``report_diff``.
"""
