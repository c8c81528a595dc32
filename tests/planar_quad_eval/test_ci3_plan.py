"""CI-3's plan: one fixed beta per reading at every noise level, and the policy sets."""

import pytest

from planar_quad_eval import paper
from planar_quad_eval.protocols.ci3.plan import CI3Plan
from policy_node.policies import MATCHED_POLICIES, POLICY_SETS, load_policy, policy_file_for
from quad_sim.scenarios import SCENARIOS, get_scenario


def test_each_reading_is_one_beta_at_every_noise_level():
    plan = CI3Plan()
    filtered = [r for r in plan.runs() if r.beta_tag != "white"]
    assert {r.beta_tag for r in filtered} == {"stated", "retention"}
    for r in filtered:  # the paper's 0.85 read as stated, and as the weight it retains
        assert r.beta == {"stated": 0.85, "retention": 0.15}[r.beta_tag]
    assert paper.BETA_READINGS == {"stated": 0.85, "retention": 0.15}
    assert len(plan.runs()) == 4 * 4 * (1 + 2 * 2)
    with pytest.raises(ValueError, match="beta reading 'implied' unknown; expected one of stated, retention"):
        plan.beta("implied")


def test_the_matched_set_runs_again_only_the_plants_with_their_own_policy():
    plan = CI3Plan(policy_set="matched")
    again = {r.scenario for r in plan.runs() if not r.same_as_nominal}
    assert again == {"heavy_payload", "agile_pitch"}
    assert plan.policy_file("payload_mismatch") == str(policy_file_for("nominal", "payload_mismatch"))
    spec = plan.spec(next(r for r in plan.runs() if r.scenario == "heavy_payload"))
    assert spec.policy_params["policy_file"].endswith("heavy_payload_ppo/policy.pt")
    assert plan.name(plan.runs()[0]).endswith("_matched")
    assert CI3Plan().spec(CI3Plan().runs()[0]).policy_params == {"policy": "torchscript"}  # as before


def test_every_matched_policy_is_shipped_loads_and_keeps_its_plant_stable():
    from policy_node.linearise import closed_loop

    assert set(MATCHED_POLICIES) == set(SCENARIOS) and POLICY_SETS == ("nominal", "matched")
    for key in SCENARIOS:
        f = policy_file_for("matched", key)
        assert (
            f.is_file()
            and (f.parent / "config.json").is_file()
            and (f.parent / "learning_curve.png").is_file()
        )
        loop = closed_loop(get_scenario(key), load_policy("torchscript", get_scenario(key), f))
        assert loop.rho < 1
    with pytest.raises(ValueError, match="policy set 'best' unknown; expected one of nominal, matched"):
        policy_file_for("best", "nominal_hover")


def test_a_matched_policy_was_trained_on_its_plant():
    import json

    for key in ("heavy_payload", "agile_pitch"):
        cfg = json.loads((policy_file_for("matched", key).parent / "config.json").read_text())
        assert cfg["scenario"] == key and cfg["timesteps"] == 600000 and cfg["seed"] == 0


def test_only_a_handshake_never_answered_is_a_start_up_failure_worth_a_retry():
    from planar_quad_eval.graph.tasks import killed_after_the_run, start_up_failure

    log = (
        "[INFO] [1.0] [quad_sim]: scenario=heavy_payload\n"
        "[ERROR] [31.0] [quad_sim]: peers not found within startup_timeout=30.0 s: no answer\n"
    )
    assert start_up_failure({"quad_sim": 1}, log).startswith("peers not found within startup_timeout=30.0 s")
    assert start_up_failure({"quad_sim": 1}, "[ERROR] [1.0] [quad_sim]: state out of bounds") is None
    assert start_up_failure({"quad_sim": 0}, log) is None
    ok = {"quad_sim": 0, "policy": 0, "suppressor": -9, "recorder": 0}
    assert killed_after_the_run(ok, []) == ["suppressor"]
    assert killed_after_the_run({**ok, "recorder": 1}, []) == []
    assert killed_after_the_run(ok, [{"node": "policy", "event": "exited"}]) == []


def _tiny_plan(**changes):
    """A one-scenario plan of two 2-step runs (white and beta 0.85), for run_row with a fake runner."""
    base = dict(
        scenarios=["nominal_hover"],
        noise_levels=[0.0],
        seeds=[0],
        rollouts=1,
        horizon=2,
        modes=["injection"],
        betas=["stated"],
        jobs=1,
    )
    return CI3Plan(**{**base, **changes})


def test_a_run_whose_node_was_killed_on_stop_keeps_its_data_as_a_warning(tmp_path, monkeypatch):
    """The launcher reports the kill as a problem "... on stop"; the bag, equal to the reference,
    stands (seen: a policy hung in rclpy's event handler at exit, its stack in the log)."""
    from planar_quad_eval.graph import tasks as runs
    from planar_quad_eval.graph.contracts import RunTask
    from planar_quad_eval.graph.spec import GraphRunResult

    bag = tmp_path / "r" / "bag"
    bag.mkdir(parents=True)
    (bag / "metadata.yaml").write_text("x")
    codes = {"quad_sim": 0, "policy": -9, "suppressor": 0, "recorder": 0}
    res = GraphRunResult(bag=bag, exit_codes=codes, wall_s=1.0, domain=7, logs={"quad_sim": ""}, events=[])
    res.problems = ["policy was killed by SIGKILL on stop"]
    monkeypatch.setattr(runs, "reference_check", lambda spec, bag: 0.0)
    plan = _tiny_plan()
    tasks = [RunTask(r, plan.spec(r), "r", str(tmp_path)) for r in plan.runs()]

    def runner(spec, out, timeout):
        return res

    rows = [runs.run_row(t, runner) for t in tasks]
    assert rows and all(r.ok for r in rows)
    assert all(
        r.warnings == ["policy did not stop within 5 s of SIGINT after the run and was SIGKILLed"]
        for r in rows
    )
    res.problems.append("episode 0 is incomplete")  # anything else still fails the run
    assert not any(runs.run_row(t, runner).ok for t in tasks)


def test_a_failed_run_is_run_again_with_the_same_spec_and_the_row_says_so(tmp_path, monkeypatch):
    from planar_quad_eval.graph import tasks as runs
    from planar_quad_eval.graph.contracts import RunTask
    from planar_quad_eval.graph.spec import GraphRunResult

    monkeypatch.setattr(runs, "reference_check", lambda spec, bag: 0.0)
    plan = _tiny_plan(noise_levels=[0.1], seeds=[3], rollouts=2)
    run = plan.runs()[1]
    seen = []

    def runner(spec, out, timeout):
        seen.append(spec)
        bag = out / "bag"
        bag.mkdir(parents=True)
        (bag / "metadata.yaml").write_text("x")
        codes = {"quad_sim": 0, "policy": -9 if len(seen) == 1 else 0, "suppressor": 0, "recorder": 0}
        events = [{"node": "policy", "event": "exited", "exit_code": -9, "t": 0.1}] if len(seen) == 1 else []
        res = GraphRunResult(bag=bag, exit_codes=codes, wall_s=1.0, domain=7, logs={}, events=events)
        res.problems = ["policy was killed by SIGKILL at t = 0.1 s mid-run (not restarted)"] if events else []
        return res

    row = runs.run_row(RunTask(run, plan.spec(run), "r", str(tmp_path)), runner)
    assert len(seen) == 2 and seen[0] == seen[1] and seen[0].seeds == [3]  # the same seeds again
    assert row.ok and row.attempts == 2
    assert row.retried_because == ["policy was killed by SIGKILL at t = 0.1 s mid-run (not restarted)"]
    seen.clear()

    def always_failing(spec, out, timeout):
        seen.clear()  # every attempt is a first one: it fails
        return runner(spec, out, timeout)

    row = runs.run_row(RunTask(run, plan.spec(run), "s", str(tmp_path)), always_failing)
    assert not row.ok and row.attempts == 1 + runs.RUN_RETRIES
