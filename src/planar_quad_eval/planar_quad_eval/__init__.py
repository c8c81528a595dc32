"""planar_quad_eval: the evaluation built on the graph, no rclpy.

``launcher`` (node processes in their own ROS domain), ``graph_run`` (one supervised graph run
into a bag), ``synthetic_protocols`` (CI-1, CI-2), ``ci3`` (CI-3 through the graph), ``suite``
(``run_suite``) and ``paper`` (every number the paper reports).
"""
