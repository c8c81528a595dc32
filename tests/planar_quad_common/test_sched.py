"""The fair scheduler's slice (planar_quad_common.sched): asked for, read back, inherited by
what the process starts, refused by name outside the kernel's bounds. Set in child processes,
so the test session's own scheduling is left as it was."""

import platform
import subprocess
import sys

import pytest

from planar_quad_common import sched

CUSTOM_SLICES = (
    platform.system() == "Linux"
    and platform.machine() in ("x86_64", "aarch64")
    and tuple(int(p) for p in platform.release().split(".")[:2] if p.isdigit()) >= (6, 12)
)


def _child(code: str) -> str:
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


@pytest.mark.skipif(
    not CUSTOM_SLICES, reason="custom fair-scheduler slices need Linux 6.12+ (x86_64, aarch64)"
)
def test_a_slice_is_applied_read_back_and_inherited():
    out = _child(
        "import subprocess, sys\n"
        "from planar_quad_common.sched import fair_slice, set_fair_slice\n"
        "before = fair_slice()\n"
        "print(before, set_fair_slice(0.0002), fair_slice())\n"
        "sys.stdout.flush()\n"
        "subprocess.run([sys.executable, '-c', 'from planar_quad_common.sched import fair_slice; "
        "print(fair_slice())'])\n"
    )
    first, child = out.splitlines()
    before, applied, read = map(float, first.split())
    assert before != 0.0002 and applied == read == 0.0002
    assert float(child) == 0.0002  # what the process started after it has its slice


@pytest.mark.parametrize("seconds", [5e-5, 0.2, -1.0])
def test_a_slice_outside_the_kernels_bounds_is_refused_by_value(seconds):
    expected = rf"slice {seconds} s refused: expected \[0.0001, 0.1\] s \(the kernel's bounds\) or 0"
    with pytest.raises(ValueError, match=expected):
        sched.set_fair_slice(seconds)


class _FakeNode:
    """What apply_sched_slice reads of a node: its parameter and its logger."""

    def __init__(self, seconds: float) -> None:
        self.seconds, self.lines = seconds, []

    def has_parameter(self, name: str) -> bool:
        return name == "sched_slice"

    def get_parameter(self, name: str):
        return type("P", (), {"value": self.seconds})()

    def get_logger(self):
        node = self
        return type(
            "L", (), {"info": node.lines.append, "warning": lambda _s, m: node.lines.append("W " + m)}
        )()


def test_a_kernel_that_cannot_is_a_warning_and_each_value_is_asked_for_once(monkeypatch):
    """A node on a kernel without custom slices runs on with the default one, said in its log;
    a worker's runs ask the kernel again only when the value changes."""
    from planar_quad_common import node as node_mod

    calls = []

    def refuse(seconds):
        calls.append(seconds)
        raise OSError(
            "slice 0.0002 s not applied: the kernel reports 0.0 s (custom slices need Linux 6.12 or later)"
        )

    monkeypatch.setattr(node_mod, "set_process_fair_slice", refuse)
    monkeypatch.setitem(node_mod._SLICE_SET, "seconds", 0.0)
    fake = _FakeNode(0.0002)
    node_mod.apply_sched_slice(fake)
    assert calls == [0.0002] and len(fake.lines) == 1
    assert fake.lines[0].startswith(
        "W sched_slice=0.0002 not applied (slice 0.0002 s not applied: the kernel"
    )
    assert fake.lines[0].endswith("); the kernel's default slice")
    monkeypatch.setattr(node_mod, "set_process_fair_slice", lambda s: calls.append(s) or 7)
    node_mod.apply_sched_slice(fake)
    node_mod.apply_sched_slice(fake)  # the same value: not asked again
    node_mod.apply_sched_slice(_FakeNode(0.0))  # back to the default: asked, nothing logged
    assert (
        calls == [0.0002, 0.0002, 0.0]
        and fake.lines[1] == "fair-scheduler slice 0.2 ms on the process's 7 threads"
    )
