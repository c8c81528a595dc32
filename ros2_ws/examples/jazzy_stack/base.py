"""A Jazzy-stack consumer for the walk-through: a mobile base on ``cmd_vel``
(geometry_msgs/TwistStamped, what Jazzy's nav2 sends by default) whose velocity follows the
command with a first-order lag, ``v+ = a v + (1 - a) u`` per axis (``a = --lag``), published as
geometry_msgs/TwistStamped on ``base/velocity`` at ``--rate`` Hz (zero-order hold of the last
command). A known linear plant, so the analysis's measured amplifier has a truth to meet.
Runs until SIGINT or SIGTERM."""

from __future__ import annotations

import argparse
import signal

import numpy as np
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--lag", type=float, default=0.8)
    args = ap.parse_args()
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.update(now=True))
    node = rclpy.create_node("base")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(TwistStamped, "base/velocity", qos)
    u, v = np.zeros(2), np.zeros(2)

    def on_cmd(msg: TwistStamped) -> None:
        u[:] = (msg.twist.linear.x, msg.twist.angular.z)

    def tick() -> None:
        v[:] = args.lag * v + (1.0 - args.lag) * u
        out = TwistStamped()
        out.header.stamp = node.get_clock().now().to_msg()
        out.header.frame_id = "base_link"
        out.twist.linear.x, out.twist.angular.z = float(v[0]), float(v[1])
        pub.publish(out)

    node.create_subscription(TwistStamped, "cmd_vel", on_cmd, qos)
    node.create_timer(1.0 / args.rate, tick)
    while not stop["now"]:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
