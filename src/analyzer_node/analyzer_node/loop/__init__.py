"""The loop's structure, no rclpy: the linearised loop's rho, G_peak, kappa(V), Kreiss bounds and
Lyapunov predictions (``structure``), the amplifier fitted from recorded transitions
(``identify``), ``ros2 run analyzer_node structure`` (``cli``)."""
