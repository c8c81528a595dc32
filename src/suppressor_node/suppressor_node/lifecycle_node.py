"""The suppressor as a lifecycle (managed) node, for stacks a lifecycle manager starts:

    ros2 run suppressor_node suppressor_lifecycle --ros-args --params-file ...

``configure`` builds the topics, core and timers from the parameters (a bad value fails the
transition, saying why, and the node stays unconfigured: the "start-up" parameters are read-only
only while configured, so a bad one can be corrected and configure tried again); ``activate``
starts answering, with a fresh filter state; ``deactivate`` stops publishing (inputs are dropped,
not filtered);
``cleanup`` and ``shutdown`` remove the topics and timers. Parameters are those of
:mod:`suppressor_node.node`.
"""

from __future__ import annotations

from typing import Any

from rclpy.lifecycle import LifecycleNode, State, TransitionCallbackReturn

from planar_quad_common.node import run_node
from suppressor_node.node import SuppressorNode


class LifecycleSuppressorNode(SuppressorNode, LifecycleNode):
    """:class:`SuppressorNode` whose topics exist from ``configure`` and which answers only
    while ``active``."""

    def __init__(self) -> None:
        super(SuppressorNode, self).__init__("suppressor")  # the Node chain, without configuring
        self.active = False
        # start-up parameters are read-only while configured, and can be corrected while not
        self.declare(locked=lambda: getattr(self, "channel", None) is not None)

    def publish(self, pub: Any, msg: Any) -> bool:
        return super().publish(pub, msg) if self.active else False

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        try:
            self.configure_channel()
        except ValueError as exc:
            self.get_logger().error(f"configure failed: {exc}")
            self.teardown_channel()
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        assert self.channel is not None
        self.channel.core.smoother.reset()  # the first input after activation starts the filter
        self.active = True
        self.get_logger().info("active: answering raw commands")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        self.active = False
        self.get_logger().info("inactive: raw commands are dropped")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self.teardown_channel()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        self.active = False
        if self.channel is not None:
            self.teardown_channel()
        return TransitionCallbackReturn.SUCCESS


def main(args: list[str] | None = None) -> int:
    return run_node(LifecycleSuppressorNode, args, prog="suppressor_lifecycle")


if __name__ == "__main__":
    raise SystemExit(main())
