"""A recorded run as arrays: states, commands and episode info per (episode, step). No rclpy.

Also checks the recording itself: every (episode, step) of every stream must appear exactly
once; :class:`RunRecord` lists what is missing or duplicated instead of guessing.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from analyzer_node.bag import read_messages
from planar_quad_common import protocol
from planar_quad_common.protocol import bag_topic


@dataclass
class RunRecord:
    """Per-topic ``{(episode, step): vector}`` tables and the ended episodes' info."""

    states: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)
    terminal: set[tuple[int, int]] = field(default_factory=set)
    commands: dict[str, dict[tuple[int, int], np.ndarray]] = field(default_factory=lambda: defaultdict(dict))
    episodes: dict[int, dict] = field(default_factory=dict)
    duplicates: Counter = field(default_factory=Counter)
    handshake_messages: int = 0

    def episode_states(self, episode: int) -> np.ndarray:
        """States x_0..x_n of one episode in step order, ``(n+1, 6)``."""
        steps = sorted(k for (e, k) in self.states if e == episode)
        return np.asarray([self.states[(episode, k)] for k in steps])

    def episode_commands(self, topic: str, episode: int) -> np.ndarray:
        """Commands of one episode on ``topic`` in step order, ``(n, 2)``."""
        table = self.commands[topic]
        steps = sorted(k for (e, k) in table if e == episode)
        return np.asarray([table[(episode, k)] for k in steps]).reshape(len(steps), -1)

    def missing_steps(self, episodes: list[int], horizon: int) -> dict[str, list[tuple[int, int]]]:
        """(episode, step) pairs absent from the state stream (0..horizon) and from each
        command stream (0..horizon-1), for the given episodes."""
        out = {"state": [(e, k) for e in episodes for k in range(horizon + 1) if (e, k) not in self.states]}
        for topic, table in self.commands.items():
            out[topic] = [(e, k) for e in episodes for k in range(horizon) if (e, k) not in table]
        return out


#: The command streams a one-vehicle run records, as a bag names them.
COMMAND_TOPICS = (
    bag_topic(protocol.RAW_COMMAND),
    bag_topic(protocol.COMMAND),
    bag_topic(protocol.SUPPRESSOR_STATUS),
)


def load_run(
    bag: str | Path,
    state_topic: str = bag_topic(protocol.STATE),
    command_topics: tuple[str, ...] = COMMAND_TOPICS,
    episode_topic: str = bag_topic(protocol.EPISODE),
) -> RunRecord:
    """Read a bag into a :class:`RunRecord` (status records are keyed like commands, by u_app)."""
    rec = RunRecord()
    for topic, _, msg in read_messages(bag, [state_topic, *command_topics, episode_topic]):
        if topic == episode_topic:
            if msg.status != 0:
                rec.episodes[int(msg.episode)] = {
                    "scenario": msg.scenario,
                    "seed": int(msg.seed),
                    "status": protocol.STATUS_NAMES.get(msg.status, "?"),
                    "steps_completed": int(msg.steps_completed),
                    "reason": msg.reason,
                    "late_commands": int(msg.late_commands),
                    "horizon": int(msg.horizon),
                }
            continue
        key = (int(msg.episode), int(msg.step))
        if key[0] == protocol.HANDSHAKE_EPISODE:
            rec.handshake_messages += 1
            continue
        if topic == state_topic:
            table, vec = rec.states, np.asarray(msg.state, dtype=float)
            if msg.terminal:
                rec.terminal.add(key)
        else:
            table = rec.commands[topic]
            vec = np.asarray(msg.u if hasattr(msg, "u") else msg.u_app, dtype=float)
        if key in table:
            rec.duplicates[(topic, *key)] += 1
        table[key] = vec
    return rec
