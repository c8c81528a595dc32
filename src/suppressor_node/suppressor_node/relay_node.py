"""Plain relay node: republishes ``quad/cmd_raw`` on ``quad/cmd`` untouched.

The baseline against which the suppressor's added per-step cost is measured (bench/), and a
stand-in when a stack wants the same topic layout without suppression.
"""

from __future__ import annotations

from planar_quad_common import protocol
from planar_quad_common.node import ManagedNode, run_node
from planar_quad_common.qos import STREAM_QOS, STREAM_WRITER_QOS
from planar_quad_msgs.msg import RotorCommand


class RelayNode(ManagedNode):
    def __init__(self) -> None:
        super().__init__("relay")
        self.pub = self.create_publisher(RotorCommand, protocol.COMMAND, STREAM_WRITER_QOS)
        self.sub = self.create_subscription(RotorCommand, protocol.RAW_COMMAND, self.pub.publish, STREAM_QOS)


def main(args: list[str] | None = None) -> int:
    return run_node(RelayNode, args, prog="relay")


if __name__ == "__main__":
    raise SystemExit(main())
