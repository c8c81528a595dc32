"""The suppressor as a lifecycle (managed) node, for stacks a lifecycle manager starts:

    ros2 run suppressor_node suppressor_lifecycle --ros-args --params-file ...

``configure`` builds the topics, core and timers from the parameters (a bad value fails the
transition, saying why, and the node stays unconfigured: the "start-up" parameters are read-only
only while configured, so a bad one can be corrected and configure tried again); ``activate``
starts answering, with a fresh filter state; ``deactivate`` stops publishing (inputs are dropped,
not filtered);
``cleanup`` and ``shutdown`` remove the topics and timers. Parameters are those of
:mod:`suppressor_node.node`. A transition that is not valid from the current state (activate while
unconfigured; configure twice, as a lifecycle manager re-sending may do) is answered
``success: false`` and logged, and the node stays in its state (rclpy's own service raised and
ended the process).
"""

from __future__ import annotations

from typing import Any

from lifecycle_msgs.srv import ChangeState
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
        self._answer_change = self._service_change_state.callback
        self._service_change_state.callback = self._on_change_state

    def _on_change_state(self, req: ChangeState.Request, resp: ChangeState.Response) -> ChangeState.Response:
        """rclpy's change_state answer, for transitions valid from the current state only."""
        state_id, state = self._state_machine.current_state
        valid = {t[0]: t[1] for t in self._state_machine.available_transitions}
        wanted = req.transition.label or req.transition.id
        if (req.transition.label and req.transition.label not in valid.values()) or (
            not req.transition.label and req.transition.id not in valid
        ):
            self.get_logger().warning(
                f"transition {wanted!r} refused: not valid from state {state!r}; valid: "
                + (", ".join(f"{label} ({tid})" for tid, label in sorted(valid.items())) or "none")
            )
            resp.success = False
            return resp
        return self._answer_change(req, resp)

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
