"""The head-to-head's plan: its size, its conditions, common random numbers, its policies."""

import json
from pathlib import Path

import pytest

from planar_quad_eval.protocols.h2h import cli as h2h_cli
from planar_quad_eval.protocols.h2h.plan import CONDITIONS, QUICK, H2HPlan, conditions, conditions_json
from policy_node.folders import trained_root
from policy_training.method_table import METHODS
from suppressor_node.filters import smoother_cutoff_hz


def _root(tmp_path, methods=("ppo", "ppo_filtered"), seeds=(0,)):
    for m in methods:
        for s in seeds:
            d = tmp_path / f"{m}_s{s}"
            d.mkdir(parents=True)
            (d / "policy.pt").write_bytes(b"")
            cfg = {"wall_s": 1.0, "timesteps": 10}
            if m == "ppo_filtered":
                cfg["policy_params"] = {"obs_command_beta": 0.3}
            (d / "config.json").write_text(json.dumps(cfg))
    return tmp_path


def test_the_full_protocol_is_every_method_seed_condition_plant_and_noise_level():
    plan = H2HPlan()
    assert plan.methods == list(METHODS) == [
        "ppo", "ppo_caps", "ppo_gradcaps", "ppo_gsde", "ppo_filtered", "sac", "sac_pink"
    ]  # fmt: skip
    assert len(plan.runs()) == 7 * 3 * 6 * 4 * 3 == 1512
    assert (plan.seeds, plan.rollouts, plan.horizon) == ([0, 1, 2], 48, 80)  # CI-3's rollouts
    assert plan.noise_levels == [0.0, 0.1, 0.2]
    assert list(CONDITIONS) == ["none", "smoother_0.85", "smoother_0.5", "smoother_0.3", "smoother_0.15",
                                "butterworth"]  # fmt: skip
    assert len({plan.name(r) for r in plan.runs()}) == 1512


def test_the_lowpass_sits_at_the_bandwidth_of_beta_0_3():
    bw = conditions_json()["butterworth"]
    assert conditions()["butterworth"].cutoff_hz(0.02) == bw["cutoff_hz"]
    assert bw["chain"] == [
        {"type": "lowpass", "cutoff_hz": pytest.approx(2.869, abs=1e-3), "kind": "butterworth"}
    ]
    assert bw["cutoff_hz"] == pytest.approx(smoother_cutoff_hz(0.3, 0.02), abs=1e-6)


def test_every_condition_and_method_sees_the_same_rollouts_and_noise(tmp_path):
    plan = H2HPlan(**{**QUICK, "noise_levels": [0.1]}, policy_root=str(_root(tmp_path)))
    specs = [(r, plan.spec(r)) for r in plan.runs()]
    assert {tuple(s.rollouts()) for _, s in specs} == {tuple(specs[0][1].rollouts())}
    assert {
        (s.suppressor["noise_std"], s.suppressor["noise_kind"], s.suppressor["mode"]) for _, s in specs
    } == {(0.1, "white", "command")}
    by = {(r.method, r.condition): s for r, s in specs}
    assert (
        by[("ppo", "none")].suppressor["beta"] == 1.0 and "filter_chain" not in by[("ppo", "none")].suppressor
    )
    assert by[("ppo", "smoother_0.3")].suppressor["beta"] == 0.3
    assert json.loads(by[("ppo", "butterworth")].suppressor["filter_chain"])[0]["type"] == "lowpass"
    # a ppo_filtered policy runs with the memory its config asks for; the others without
    assert by[("ppo_filtered", "none")].policy_params["obs_command_beta"] == 0.3
    assert "obs_command_beta" not in by[("ppo", "none")].policy_params
    assert by[("ppo", "none")].policy_params["policy_file"].endswith("ppo_s0/policy.pt")


def test_unknown_methods_conditions_and_missing_policies_are_named(tmp_path, capsys):
    with pytest.raises(ValueError, match="condition\\(s\\) \\['kalman'\\] unknown"):
        H2HPlan(conditions=["kalman"])
    with pytest.raises(ValueError, match="method\\(s\\) \\['td3'\\] unknown"):
        H2HPlan(methods=["td3"])
    root = _root(tmp_path / "root", methods=("ppo",))
    plan = H2HPlan(**QUICK, policy_root=str(root))
    assert plan.missing_policies() == ["ppo_filtered_s0"]
    with pytest.raises(FileNotFoundError, match="train_methods --methods ppo_filtered --seeds 0"):
        plan.spec(next(r for r in plan.runs() if r.method == "ppo_filtered"))
    code = h2h_cli.main(["--quick", "--out", str(tmp_path / "out"), "--policy-root", str(root)])
    assert code == 2 and "trained policies missing: ppo_filtered_s0" in capsys.readouterr().err
    assert h2h_cli.main(["--quick", "--out", str(tmp_path / "o2"), "--methods", "td3"]) == 2
    assert "h2h: error: method(s) ['td3'] unknown" in capsys.readouterr().err


def test_run_suite_only_h2h_runs_the_quick_plan_into_its_report(tmp_path, monkeypatch):
    """The suite's wiring (the protocol itself runs in tests/graph/test_h2h.py)."""
    from planar_quad_eval import suite

    seen = {}

    class Backend:
        def close(self):
            seen["closed"] = True

    def run_h2h(plan, out, quick, backend):
        seen.update(plan=plan, out=out, quick=quick, backend=backend)
        rep = {k: [k] for k in ("leaderboard", "composition", "structure")}
        return rep | {"graph_runs": 6, "graph_wall_s": 1.5, "pooling": "p", "figures": ["h2h_pareto.png"]}, 0

    monkeypatch.setattr(suite, "make_backend", lambda *a, **k: Backend())
    monkeypatch.setattr(h2h_cli, "run_h2h", run_h2h)
    out = tmp_path / "suite"
    assert suite.main(["--quick", "--only", "h2h", "--out", str(out)]) == 0
    assert seen["quick"] and seen["out"] == out / "h2h" and seen["closed"]
    assert (seen["plan"].methods, seen["plan"].noise_levels, len(seen["plan"].runs())) == (
        QUICK["methods"], QUICK["noise_levels"], 6
    )  # fmt: skip
    report = json.loads((out / "report.json").read_text())
    assert report["h2h"]["graph_runs"] == 6 and report["h2h"]["leaderboard"] == ["leaderboard"]
    assert "h2h/h2h_pareto.png" in report["figures"]
    assert "## Head-to-head against training-time smoothing" in (out / "report.md").read_text()


def test_an_unreachable_ray_cluster_is_an_error_and_ctrl_c_one_line(tmp_path, capsys, monkeypatch):
    code = h2h_cli.main(
        ["--quick", "--backend", "ray", "--address", "127.0.0.1:1", "--out", str(tmp_path / "ray")]
    )
    err = capsys.readouterr().err
    assert code == 2 and "h2h: error: no Ray cluster answers at '127.0.0.1:1'" in err, err

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(h2h_cli, "run_h2h", interrupted)
    assert h2h_cli.main(["--quick", "--out", str(tmp_path / "int")]) == 130
    err = capsys.readouterr().err
    assert err.strip().endswith(f"h2h: interrupted; no report written (runs done so far: {tmp_path / 'int'})")


def _copy_shipped(root, names=("ppo_s0", "ppo_filtered_s0")):
    import shutil

    for n in names:
        shutil.copytree(trained_root() / n, root / n)
    return root


@pytest.mark.parametrize("damage", ["truncated_policy", "no_config", "corrupt_config", "config_not_object"])
def test_a_bad_policy_of_the_plan_is_exit_2_naming_the_file_before_any_run(
    tmp_path, capsys, monkeypatch, damage
):
    """Issue 32 item 4: 71 s of graph runs, then a traceback from the reference check."""
    root = _copy_shipped(tmp_path / "root")
    folder = root / "ppo_filtered_s0"
    if damage == "truncated_policy":
        (folder / "policy.pt").write_bytes((folder / "policy.pt").read_bytes()[:3000])
        expected = f"policy_file '{folder / 'policy.pt'}' is "
    elif damage == "no_config":
        (folder / "config.json").unlink()
        expected = f"policy ppo_filtered_s0 is missing ({folder}: no config.json)"
    elif damage == "corrupt_config":
        (folder / "config.json").write_text('{"timesteps": 10,')
        expected = f"config '{folder / 'config.json'}' cannot be read as JSON"
    else:
        (folder / "config.json").write_text("[1, 2]")
        expected = f"config '{folder / 'config.json'}': expected a JSON object with timesteps, wall_s"
    monkeypatch.setattr(h2h_cli, "run_h2h", lambda *a, **k: pytest.fail("a graph run started"))
    code = h2h_cli.main(["--quick", "--out", str(tmp_path / "out"), "--policy-root", str(root)])
    err = capsys.readouterr().err
    assert code == 2 and expected in err and "Traceback" not in err, err


def test_a_figure_that_cannot_be_drawn_never_costs_the_report(tmp_path):
    """Issue 32 item 5: a learning curve of its header only (``train --timesteps 1``) raised
    IndexError after every graph run, and no report.json or report.md was written."""
    root = _copy_shipped(tmp_path / "root")
    (root / "ppo_s0" / "learning_curve.csv").write_text("timesteps,episode_return,episode_length\n")
    plan = H2HPlan(**QUICK, policy_root=str(root))
    out = tmp_path / "out"
    out.mkdir()
    assert h2h_cli.learning_curves_figure(plan, out) == ["h2h_learning_curves.png"]

    def broken(rep, out):
        raise IndexError("index 0 is out of bounds")

    names, problems = h2h_cli.drawn((broken, ({}, out)), (h2h_cli.learning_curves_figure, (plan, out)))
    assert names == ["h2h_learning_curves.png"]
    assert problems == ["broken not drawn: IndexError: index 0 is out of bounds"]


@pytest.mark.parametrize("where", ["file", "under_file", "under_proc"])
def test_h2h_output_folders_and_addresses_are_checked_before_the_work(tmp_path, capsys, monkeypatch, where):
    """Issue 32 items 14 and 16: tracebacks after the runs, and --address ignored without ray."""
    monkeypatch.setattr(h2h_cli, "run_h2h", lambda *a, **k: pytest.fail("a graph run started"))
    target = tmp_path / "f"
    if where == "file":
        target.write_text("x")
        expected = "is a file, not a folder"
    elif where == "under_file":
        target.write_text("x")
        target = target / "sub"
        expected = "cannot be made or written"
    else:  # unwritable whoever runs it, root included
        target = Path("/proc/planar_quad_h2h_out")
        expected = "cannot be made or written"
    assert h2h_cli.main(["--quick", "--out", str(target)]) == 2
    assert expected in capsys.readouterr().err
    assert h2h_cli.main(["--quick", "--out", str(tmp_path / "o"), "--address", "127.0.0.1:6379"]) == 2
    assert "h2h: error: --address '127.0.0.1:6379' is for --backend ray" in capsys.readouterr().err
