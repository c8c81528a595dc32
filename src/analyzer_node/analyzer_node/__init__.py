"""analyzer_node: rosbag2/MCAP recorder node, bag I/O, graph launcher and offline tools."""
