"""The suppressor's channels without ROS: the output boundary check holds whatever came before."""

import numpy as np

from planar_quad_common import cdr
from suppressor_node.adapters import ADAPTERS
from suppressor_node.channels import VehicleChannel
from suppressor_node.core import StepResult, config_from_params
from suppressor_node.watchdog import Watchdog


class _Log:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def info(self, m: str) -> None:
        self.lines.append(m)

    warning = info


class _Pub:
    def __init__(self) -> None:
        self.sent: list = []

    def publish(self, m) -> None:
        self.sent.append(m)


class _Host:
    """What a channel uses of the node, in memory."""

    def __init__(self) -> None:
        self.p = {"publish_status": False, "max_step_skip": 1000, "safe_command": [0.0, 0.0]}
        self.log = _Log()
        self.watchdog = Watchdog(self.log)
        self.pubs: list[_Pub] = []

    def get_logger(self) -> _Log:
        return self.log

    def create_publisher(self, *_args) -> _Pub:
        self.pubs.append(_Pub())
        return self.pubs[-1]

    def create_subscription(self, *_args, **_kw) -> None:
        return None

    def publish(self, pub, msg) -> bool:
        pub.publish(msg)
        return True

    def config(self):
        return config_from_params({"beta": 0.5})

    def safe_command(self) -> np.ndarray:
        return np.zeros(2)


def _raw(step: int, u) -> bytes:
    return cdr.encode_command(cdr.header(0, 0, ""), 0, step, u)


def test_a_non_finite_applied_command_never_goes_out_and_the_filter_goes_on_from_the_held_one():
    host = _Host()
    ch = VehicleChannel(host, ADAPTERS["rotor_command"], 2, qos=None, pub_qos=None)
    ch._on_raw(_raw(0, [0.4, 0.4]))
    good = ch.core.step

    def overflowing(u, step=None):  # a stage that produced inf (e.g. an overflowing filter)
        res = good(u, step)
        return StepResult(res.u_pi, res.eta, res.u_raw, np.array([np.inf, 0.0]))

    ch.core.step = overflowing
    ch._on_raw(_raw(1, [0.2, 0.2]))
    ch.core.step = good
    ch._on_raw(_raw(2, [0.0, 0.0]))
    sent = [cdr.decode_command_tuple(m)[2] for m in host.pubs[0].sent]
    assert sent[0] == (0.4, 0.4) and sent[1] == (0.4, 0.4)  # held, never inf
    assert sent[2] == (0.2, 0.2)  # the filter went on from the held 0.4: 0.5 * 0.4 + 0.5 * 0.0
    assert ch.rejected == 1 and any("non-finite applied command" in line for line in host.log.lines)
