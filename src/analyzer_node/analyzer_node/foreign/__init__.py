"""Any robot's bag (a foreign bag), no rclpy: decoded by its own schemas (``read``), numeric
fields by path (``fields``), its streams as episodes (``episodes``), their metrics and the
measured amplifier (``analysis``), ``analyze --state ... --command ...`` (``cli``)."""
