"""Plain relay node: republishes ``quad/cmd_raw`` on ``quad/cmd`` untouched.

The baseline against which the suppressor's added per-step cost is measured (bench/), and a
stand-in when a stack wants the same topic layout without suppression.
"""

from __future__ import annotations

from planar_quad_msgs.msg import RotorCommand
from quad_sim.ros_util import STREAM_QOS, ManagedNode, run_node


class RelayNode(ManagedNode):
    def __init__(self) -> None:
        super().__init__("relay")
        self.pub = self.create_publisher(RotorCommand, "quad/cmd", STREAM_QOS)
        self.sub = self.create_subscription(RotorCommand, "quad/cmd_raw", self.pub.publish, STREAM_QOS)


def main(args: list[str] | None = None) -> int:
    return run_node(RelayNode, args, prog="relay")


if __name__ == "__main__":
    raise SystemExit(main())
