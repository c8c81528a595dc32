"""policy_training: how the policies the policy node serves are trained, no rclpy.

``method_table`` (the head-to-head's training methods as data, no torch), ``models`` (each
method's env and SB3 model), ``train`` / ``train_methods`` (training, export, a policy folder
written whole or not at all), ``evaluate`` (a policy in process on every scenario).
"""
