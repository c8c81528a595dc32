"""Message adapters: the command types the suppressor filters, as vectors. No rclpy.

Each adapter unpacks a message to ``(vector, counters)``, where counters are the message's
``(episode, step)`` when it carries them, and packs a vector back into a message of the same
type (header and counters copied from the input). RotorCommand, the lockstep chain's type, and
ActionCommand, a Gymnasium plant's, are taken and sent as serialized CDR (``raw``,
:mod:`planar_quad_common.cdr`, :mod:`planar_quad_common.gym_cdr`): the same message on the wire
without building message objects on the critical path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from geometry_msgs.msg import Twist, TwistStamped
from std_msgs.msg import Float64MultiArray

from planar_quad_common import cdr, gym_cdr, protocol
from planar_quad_msgs.msg import ActionCommand, RotorCommand

#: The default topics of a message family: raw commands in, applied commands out, the status
#: and the plant's episode records (remappable like any topic).
QUAD_TOPICS = {
    "raw": protocol.RAW_COMMAND,
    "command": protocol.COMMAND,
    "status": protocol.SUPPRESSOR_STATUS,
    "episode": protocol.EPISODE,
}
GYM_TOPICS = {
    "raw": protocol.GYM_RAW_COMMAND,
    "command": protocol.GYM_COMMAND,
    "status": protocol.GYM_SUPPRESSOR_STATUS,
    "episode": protocol.GYM_EPISODE,
}


@dataclass(frozen=True)
class Adapter:
    name: str
    msg_type: type
    fixed_dim: int | None  # None: any length (taken from the action_dim parameter)
    #: Messages are taken and sent serialized (subscribe with ``raw=True``, publish bytes).
    raw: bool = False
    topics: tuple[tuple[str, str], ...] = tuple(QUAD_TOPICS.items())

    @property
    def counted(self) -> bool:
        """True when messages carry (episode, step) counters (RotorCommand, ActionCommand, taken raw)."""
        return self.msg_type in (RotorCommand, ActionCommand)

    def topic(self, role: str) -> str:
        """The default topic of ``role`` (raw, command, status, episode) for this message family."""
        return dict(self.topics)[role]

    def unpack(self, msg: Any) -> tuple[np.ndarray, tuple[int, int] | None]:
        """``(vector, counters)``; a raw message that is not a decodable RotorCommand (ActionCommand)
        raises ValueError saying why."""
        if self.msg_type is ActionCommand:
            episode, step, u = gym_cdr.decode_action(msg)
            return u.copy(), (episode, step)
        if self.raw:  # RotorCommand
            episode, step, u = cdr.decode_command_tuple(msg)
            return np.array(u), (episode, step)
        if self.msg_type in (Twist, TwistStamped):
            tw = msg.twist if self.msg_type is TwistStamped else msg
            lin, ang = tw.linear, tw.angular
            return np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z], dtype=float), None
        return np.asarray(msg.data, dtype=float), None

    def pack(
        self, vec: np.ndarray, template: Any | None, counters: tuple[int, int] | None, stamp: Any = None
    ) -> Any:
        """A message of this type carrying ``vec``. TwistStamped copies the input's header
        (frame and stamp); ``stamp`` (a builtin_interfaces/Time) replaces the stamp."""
        if self.msg_type is ActionCommand:
            return gym_cdr.encode_action(self.header_bytes(template), *(counters or (0, 0)), vec)
        if self.raw:  # RotorCommand: counters always known
            return cdr.encode_command(
                self.header_bytes(template), *(counters or (0, 0)), np.asarray(vec, dtype=float).tolist()
            )
        vec = np.asarray(vec, dtype=float)
        if self.msg_type in (Twist, TwistStamped):
            out = TwistStamped() if self.msg_type is TwistStamped else Twist()
            tw = out.twist if self.msg_type is TwistStamped else out
            tw.linear.x, tw.linear.y, tw.linear.z = (float(v) for v in vec[:3])
            tw.angular.x, tw.angular.y, tw.angular.z = (float(v) for v in vec[3:6])
            if self.msg_type is TwistStamped:
                if template is not None:
                    out.header.frame_id = template.header.frame_id
                    out.header.stamp = template.header.stamp
                if stamp is not None:
                    out.header.stamp = stamp
            return out
        out = Float64MultiArray()
        if template is not None:
            out.layout = template.layout
        out.data = vec.tolist()
        return out

    def header_bytes(self, template: Any | None) -> bytes:
        """The serialized std_msgs/Header of a message this adapter took, for the answer and
        the status that report on it (an empty one for Twist and Float64MultiArray, which
        have none)."""
        if self.raw and template is not None:
            return cdr.header_bytes(template)
        return cdr.EMPTY_HEADER


#: The stamp a TwistStamped answer carries: the input's (``input``) or the time of smoothing (``now``).
STAMP_POLICIES = ("input", "now")

ADAPTERS = {
    "rotor_command": Adapter("rotor_command", RotorCommand, 2, raw=True),
    # a Gymnasium plant's command (gym_sim), any length: gym/cmd_raw -> gym/cmd
    "action_command": Adapter(
        "action_command", ActionCommand, None, raw=True, topics=tuple(GYM_TOPICS.items())
    ),
    "float64_multi_array": Adapter("float64_multi_array", Float64MultiArray, None),
    "twist": Adapter("twist", Twist, 6),
    "twist_stamped": Adapter("twist_stamped", TwistStamped, 6),
}
