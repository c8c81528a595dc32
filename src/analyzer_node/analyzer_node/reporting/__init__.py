"""Report helpers, no rclpy: the one JSON encoder (``jsonio``) and Markdown sections (``markdown``)."""
