"""The graph's own bags, no rclpy: complete episodes streamed (``episodes``), a run as arrays
(``records``), the per-condition analysis and paired reductions (``analysis``, rows in
``results``), read on every core (``parallel``)."""
