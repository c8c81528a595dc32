"""The watchdog's bookkeeping, on a clock of the test's own."""

from suppressor_node.watchdog import Watchdog


class _Log:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def info(self, m: str) -> None:
        self.lines.append(m)

    def warning(self, m: str) -> None:
        self.lines.append(m)


def test_due_rest_release_and_episode_start():
    now = [0.0]
    log = _Log()
    w = Watchdog(log, clock=lambda: now[0])
    assert not w.safe_command_due(0.2, [0.0])  # rests until a command was due
    w.episode_started(answered_before=False)
    now[0] = 5.0
    assert not w.safe_command_due(0.2, [0.0])  # nothing answered yet: still resting
    w.raw_arrived()
    now[0] = 5.1
    assert not w.safe_command_due(0.2, [0.0])
    now[0] = 5.3
    assert w.safe_command_due(0.2, [0.0]) and w.active and w.safe_command_due(0.2, [0.0])
    assert log.lines == ["no raw command for 0.2 s: publishing safe_command [0.0]"]  # said once
    w.raw_arrived()
    assert not w.active and log.lines[-1] == "raw commands are back: watchdog released"
    w.rest()
    now[0] = 9.0
    assert not w.safe_command_due(0.2, [0.0])  # between episodes: none due
    w.episode_started(answered_before=True)  # a policy dead between episodes is caught
    now[0] = 9.3
    assert w.safe_command_due(0.2, [0.0])
    assert not w.safe_command_due(0.0, [0.0])  # timeout 0: off
