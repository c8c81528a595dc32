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
