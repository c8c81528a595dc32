"""analyzer_node: the recorder, bags and their offline analysis, by capability.

``nodes`` (the recorder and replay nodes: rclpy), ``bag`` (rosbag2/MCAP I/O, ``recover``),
``graph_bags`` (the graph's own bags: episodes, runs, the analysis with bootstrap CIs),
``foreign`` (any robot's bag: decoded by its own schemas, fields by path, the same metrics and
the measured amplifier), ``loop`` (the linearised loop's structure, the fitted amplifier,
``structure``), ``metrics`` (the paper's rollout metrics, the one place their formulas live),
``reporting`` (JSON and Markdown of the reports) and ``analyze_cli`` (``analyze``, above both
analysis wings).
"""
