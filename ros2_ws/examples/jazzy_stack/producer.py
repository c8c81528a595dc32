"""A Jazzy-stack command producer for the walk-through: geometry_msgs/TwistStamped on
``cmd_vel_nav`` (where nav2's controller server publishes on Jazzy, ahead of its velocity
smoother) at ``--rate`` Hz, a square wave in linear.x and angular.z plus seeded white noise:
a policy's or planner's jittery output. Publishes ``--count`` commands, then exits."""

from __future__ import annotations

import argparse
import time

import numpy as np
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--count", type=int, default=400)
    ap.add_argument("--noise", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--wait-subscribers", type=int, default=2, help="readers to wait for (suppressor, recorder)"
    )
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("cmd_vel_producer")
    pub = node.create_publisher(
        TwistStamped, "cmd_vel_nav", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    )
    deadline = time.monotonic() + 60
    while pub.get_subscription_count() < args.wait_subscribers and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    rng = np.random.default_rng(args.seed)
    period, t0 = 1.0 / args.rate, time.monotonic()
    for k in range(args.count):
        square = 0.5 if (k // 40) % 2 == 0 else -0.5
        msg = TwistStamped()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.header.frame_id = "base_link"
        msg.twist.linear.x = square + args.noise * float(rng.standard_normal())
        msg.twist.angular.z = -square + args.noise * float(rng.standard_normal())
        pub.publish(msg)
        time.sleep(max(0.0, t0 + (k + 1) * period - time.monotonic()))
    pub.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
