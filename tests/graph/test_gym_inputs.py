"""Bad input on a Gymnasium plant's graph: an unknown env id and a policy of the wrong size are
refused at start-up (exit 2, the value named); a command of the wrong length is refused and
counted at runtime; NaN in an observation or a reward ends the episode with its reason, and the
bag keeps everything recorded up to it."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_refused
from gym_policies import sb3_policy

from analyzer_node.gym_bags import read_gym_bag
from planar_quad_common.protocol import HANDSHAKE_EPISODE
from planar_quad_eval.graph.gym_reference import gym_differences, gym_reference_rollouts
from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec
from planar_quad_msgs.msg import ActionCommand, SuppressorStatus

pytestmark = pytest.mark.graph
GYM_TESTS = Path(__file__).resolve().parents[1] / "gym_sim"


@pytest.mark.parametrize(
    "args, expected",
    [
        (["env_id:=Hoppr-v5"], "env_id 'Hoppr-v5' is not a registered Gymnasium env; close: Hopper-v5"),
        (["env_id:=CartPole-v1"], "env_id 'CartPole-v1': its action space is Discrete(2)"),
        (["env_kwargs:=not json"], "env_kwargs 'not json' is not JSON"),
        (["obs_noise_std:=[0.1, 0.2]"], "obs_noise_std=[0.1, 0.2]: expected one finite value >= 0 or 3"),
    ],
    ids=["unknown-id", "discrete", "bad-kwargs", "noise-size"],
)
def test_the_simulator_refuses_bad_envs_at_start_up(graph, args, expected):
    out = run_refused(graph, "gym_sim", "sim", *[a for x in args for a in ("-p", x)])
    assert out.returncode == 2, out
    assert expected in out.stderr and "Traceback" not in out.stderr


def test_a_policy_of_the_wrong_observation_size_is_refused(graph, tmp_path):
    files = sb3_policy("Pendulum-v1", tmp_path)
    out = run_refused(
        graph,
        "policy_node",
        "policy",
        "-p",
        "env_id:=Hopper-v5",
        "-p",
        "policy:=sb3",
        "-p",
        f"policy_file:={files['sb3']}",
    )
    assert out.returncode == 2, out
    assert (
        f"policy_file '{files['sb3']}' takes observations of 3 values; the env of Hopper-v5 observes 11"
        in out.stderr
    )
    out = run_refused(graph, "policy_node", "policy", "-p", "env_id:=Hopper-v5")
    assert out.returncode == 2 and "needs a policy file" in out.stderr, out


def test_a_command_of_the_wrong_length_is_refused_and_counted(graph, probe):
    node = graph.start(
        "suppressor_node",
        "suppressor",
        "suppressor",
        params={"message_type": "action_command", "action_dim": 3, "beta": 0.5, "watchdog_timeout": 0.0},
    )
    out = probe.collect(ActionCommand, "/gym/cmd")
    status = probe.collect(SuppressorStatus, "/gym/suppressor/status")
    pub = probe.publisher(ActionCommand, "/gym/cmd_raw")
    assert probe.wait_matched(pub, outputs=(out, status), timeout=30)
    make = lambda: ActionCommand(episode=HANDSHAKE_EPISODE, step=0, u=[0.0, 0.0, 0.0])  # noqa: E731
    assert probe.prime_handshake(pub, make, (out, status)), node.log()
    for k, u in enumerate([[0.2, 0.4, 0.6], [1.0, 2.0], [0.4, 0.0, 0.2]]):
        pub.publish(ActionCommand(episode=0, step=k, u=u))
        assert probe.spin_until(lambda k=k: len(out) > k and len(status) > k, 10), node.log()
    us = [np.asarray(m.u) for m in out]
    assert np.array_equal(us[1], us[0])  # the refused one is answered by the last valid command
    assert np.allclose(
        us[2], 0.5 * np.array([0.2, 0.4, 0.6]) + 0.5 * np.array([0.4, 0.0, 0.2]), rtol=0, atol=0
    )
    assert [s.rejected_count for s in status] == [0, 1, 1]
    assert "length 2, expected 3" in node.log()


@pytest.mark.parametrize("what", ["observation", "reward"])
def test_nan_ends_the_episode_and_the_bag_keeps_what_came_before(tmp_path, monkeypatch, what):
    monkeypatch.setenv("PYTHONPATH", f"{GYM_TESTS}:{__import__('os').environ.get('PYTHONPATH', '')}")
    sys.path.insert(0, str(GYM_TESTS))
    env_id, kwargs = "nan_env:NanEnv-v0", {"nan_at": 6, "what": what}
    files = sb3_policy(env_id, tmp_path / "policy", kwargs)
    spec = GraphRunSpec(
        env_id=env_id,
        env_kwargs=kwargs,
        seeds=[0],
        n_episodes=2,
        horizon=10,
        fleet_size=2,
        policy_params={"policy": "sb3", "policy_file": str(files["sb3"])},
        suppressor={"beta": 0.5},
    )
    result = run_graph(spec, tmp_path / "run", timeout=120)
    assert result.ok, (result.exit_codes, result.logs)
    episodes, scan = read_gym_bag(result.bag)
    assert scan.complete and len(episodes) == 2
    for e in episodes:
        assert e.status == "aborted" and "nan" in e.reason.lower() and "step 6" in e.reason
        assert len(e.observations) == 7 and len(e.u_app) == 6  # steps 0..6 recorded, the NaN one included
    assert any("aborted" in p for p in result.problems)
    diff = gym_differences(result.bag, gym_reference_rollouts(spec))
    assert diff["u_app"] == 0.0 and diff["u_pi"] == 0.0
