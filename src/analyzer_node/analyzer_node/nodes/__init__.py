"""The recorder and replay nodes (rclpy): the graph's topics into a rosbag2/MCAP bag, and a bag
back onto topics."""
