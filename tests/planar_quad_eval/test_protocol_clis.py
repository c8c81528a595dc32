"""Every protocol's command line: one shared argument set, one output-folder check, one rule for
Ctrl-C and an unreachable cluster; run_suite iterates the protocols' registry."""

from __future__ import annotations

import subprocess
import sys

import pytest

from planar_quad_eval import suite
from planar_quad_eval.protocols.ci3 import cli as ci3_cli
from planar_quad_eval.protocols.h2h import cli as h2h_cli
from planar_quad_eval.protocols.sweep import cli as sweep_cli
from planar_quad_eval.protocols.synthetic import cli as synthetic_cli

GRAPH_CLIS = {"run_suite": suite.main, "ci3": ci3_cli.main, "sweep": sweep_cli.main, "h2h": h2h_cli.main}
SHARED = ("--out", "--quick", "--jobs", "--backend", "--address", "--seeds")


def _help(main, capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("prog", list(GRAPH_CLIS))
def test_every_graph_protocol_takes_the_shared_arguments(prog, capsys):
    text = _help(GRAPH_CLIS[prog], capsys)
    assert all(opt in text for opt in SHARED), text
    assert "refused at once when nothing answers there" in text  # the one --address help


def test_the_synthetic_protocols_take_the_shared_output_arguments(capsys):
    text = _help(synthetic_cli.main, capsys)
    assert "--out" in text and "--quick" in text and "--seed " in text


@pytest.mark.parametrize("prog", list(GRAPH_CLIS))
def test_an_unreachable_ray_address_is_refused_at_once(prog, tmp_path, capsys):
    """Issue 33: ``sweep`` had no --backend/--address at all."""
    argv = ["--quick", "--backend", "ray", "--address", "127.0.0.1:1", "--out", str(tmp_path / "o")]
    if prog == "h2h":
        argv += ["--conditions", "none"]
    assert GRAPH_CLIS[prog](argv) == 2
    err = capsys.readouterr().err
    assert f"{prog}: error: no Ray cluster answers at '127.0.0.1:1'" in err, err
    assert "Traceback" not in err


@pytest.mark.parametrize("prog", list(GRAPH_CLIS))
def test_an_address_without_ray_and_a_full_output_folder_are_refused_before_any_work(prog, tmp_path, capsys):
    assert GRAPH_CLIS[prog](["--quick", "--address", "127.0.0.1:6379", "--out", str(tmp_path / "a")]) == 2
    assert f"{prog}: error: --address '127.0.0.1:6379' is for --backend ray" in capsys.readouterr().err
    full = tmp_path / "full"
    full.mkdir()
    (full / "report.json").write_text("{}")
    assert GRAPH_CLIS[prog](["--quick", "--out", str(full)]) == 2
    assert f"output folder {str(full)!r} exists and is not empty" in capsys.readouterr().err
    assert GRAPH_CLIS[prog](["--quick", "--jobs", "0", "--out", str(tmp_path / "j")]) == 2
    assert "--jobs must be >= 1, got 0" in capsys.readouterr().err


def test_ctrl_c_in_the_sweep_stops_its_workers_and_exits_130(tmp_path, capsys, monkeypatch):
    closed = []

    class Backend:
        def close(self):
            closed.append(True)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_cli, "make_backend", lambda *a, **k: Backend())
    monkeypatch.setattr(sweep_cli, "run_sweep", interrupted)
    out = tmp_path / "int"
    assert sweep_cli.main(["--quick", "--out", str(out)]) == 130 and closed == [True]
    assert (
        capsys.readouterr().err.strip() == f"sweep: interrupted; no report written (runs done so far: {out})"
    )


def test_seeds_reach_every_graph_protocols_plan(tmp_path):
    import argparse

    from planar_quad_eval.protocols import common

    ap = argparse.ArgumentParser(prog="t")
    common.add_arguments(ap, "q")
    ci3_cli.add_arguments(ap)
    h2h_cli.add_arguments(ap)
    args = ap.parse_args(["--out", str(tmp_path), "--quick", "--seeds", "4", "5"])
    assert ci3_cli.plan_of(args, "nominal").seeds == [4, 5]
    assert sweep_cli.plan_of(args).seeds == [4, 5]
    assert h2h_cli.plan_of(args).seeds == [4, 5]
    with pytest.raises(SystemExit):
        ap.parse_args(["--out", str(tmp_path), "--seeds", "-1"])


def test_run_suite_offers_exactly_the_protocols_of_its_registry():
    keys = [k for p in suite.PROTOCOLS for k in p.keys]
    assert keys == ["ci1", "ci2", "ci3", "sweep", "h2h"]
    only = next(a for a in suite._parser()._actions if a.dest == "only")
    assert list(only.choices) == keys


def test_the_head_to_heads_plan_is_read_without_torch():
    """Issue 33: listing seven method names imported torch (about 5 s of the driver's start-up)."""
    code = (
        "import sys\n"
        "from planar_quad_eval.protocols.h2h.plan import H2HPlan\n"
        "plan = H2HPlan()\n"
        "assert len(plan.runs()) == 1512 and len(plan.methods) == 7\n"
        "print(sorted(m for m in sys.modules if m == 'torch' or m.startswith('torch.')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
