"""Message adapters: the command types the suppressor filters, as vectors. No rclpy.

Each adapter unpacks a message to ``(vector, counters)``, where counters are the message's
``(episode, step)`` when it carries them, and packs a vector back into a message of the same
type (header and counters copied from the input).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from geometry_msgs.msg import Twist
from std_msgs.msg import Float64MultiArray

from planar_quad_msgs.msg import RotorCommand


@dataclass(frozen=True)
class Adapter:
    name: str
    msg_type: type
    fixed_dim: int | None  # None: any length (taken from the action_dim parameter)

    @property
    def counted(self) -> bool:
        """True when messages carry (episode, step) counters."""
        return self.msg_type is RotorCommand

    def unpack(self, msg: Any) -> tuple[np.ndarray, tuple[int, int] | None]:
        if self.msg_type is RotorCommand:
            return np.asarray(msg.u, dtype=float), (int(msg.episode), int(msg.step))
        if self.msg_type is Twist:
            lin, ang = msg.linear, msg.angular
            return np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z], dtype=float), None
        return np.asarray(msg.data, dtype=float), None

    def pack(self, vec: np.ndarray, template: Any | None, counters: tuple[int, int] | None) -> Any:
        vec = np.asarray(vec, dtype=float)
        if self.msg_type is RotorCommand:
            out = RotorCommand()
            if template is not None:
                out.header = template.header
            if counters is not None:
                out.episode, out.step = counters
            out.u = vec
            return out
        if self.msg_type is Twist:
            out = Twist()
            out.linear.x, out.linear.y, out.linear.z = (float(v) for v in vec[:3])
            out.angular.x, out.angular.y, out.angular.z = (float(v) for v in vec[3:6])
            return out
        out = Float64MultiArray()
        if template is not None:
            out.layout = template.layout
        out.data = vec.tolist()
        return out


ADAPTERS = {
    "rotor_command": Adapter("rotor_command", RotorCommand, 2),
    "float64_multi_array": Adapter("float64_multi_array", Float64MultiArray, None),
    "twist": Adapter("twist", Twist, 6),
}
