"""ppo_filtered's deployment: a policy whose memory is the training env's filter state."""

import numpy as np
import pytest
import torch

from policy_node.memory import CommandMemoryPolicy
from policy_node.policies import policy_from_params
from policy_training.gym_env import ObservedCommand, PlanarQuadHoverEnv
from quad_sim.controllers import policy_batch
from quad_sim.scenarios import get_scenario
from suppressor_node.gym_wrapper import SuppressorWrapper


@pytest.fixture(scope="module")
def actor(tmp_path_factory):
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(8, 16), torch.nn.Tanh(), torch.nn.Linear(16, 2))
    path = tmp_path_factory.mktemp("memory") / "policy.pt"
    torch.jit.script(net).save(str(path))
    return path


def test_the_memory_is_the_training_envs_observed_command_step_by_step(actor):
    beta = 0.3
    pol = CommandMemoryPolicy(actor, beta)
    env = ObservedCommand(SuppressorWrapper(PlanarQuadHoverEnv(horizon=40, seed=9), beta=beta))
    for _ in range(2):  # two episodes: the memory restarts at step 0
        obs, _ = env.reset()
        for step in range(40):
            x = env.unwrapped.sim.state.copy()
            seen = np.zeros(2) if step == 0 else pol.last[0].copy()  # the memory it observes now
            u = pol.batch_at(x[None], step)[0]
            # what the policy observed is what the env showed (float32 in the env)
            assert np.allclose(np.concatenate([x, seen]), obs, atol=1e-6)
            obs, _, term, trunc, _ = env.step(np.clip(u, -1, 1))
            assert np.array_equal(pol.last, env.env.last.u_app[None])
            if term or trunc:
                break


def test_steps_out_of_order_are_refused_and_the_node_params_build_it(actor):
    pol = policy_from_params(
        {"policy": "torchscript", "policy_file": str(actor), "obs_command_beta": 0.5}, get_scenario("NH")
    )
    assert isinstance(pol, CommandMemoryPolicy) and pol.beta == 0.5
    xs = np.zeros((3, 6))
    policy_batch(pol, xs, 0)
    policy_batch(pol, xs, 1)
    with pytest.raises(ValueError, match="needs the steps of an episode in order, from step 0"):
        policy_batch(pol, xs, 1)  # a repeat
    with pytest.raises(ValueError, match="for one batch size"):
        policy_batch(pol, xs[:2], 2)
    with pytest.raises(ValueError, match="keeps a memory: it needs the step"):
        policy_batch(pol, xs)
    with pytest.raises(ValueError, match="needs policy torchscript and its policy_file"):
        policy_from_params(
            {"policy": "onnx", "policy_file": "x.onnx", "obs_command_beta": 0.3}, get_scenario("NH")
        )
    with pytest.raises(ValueError, match="takes no observation/action spec"):
        policy_from_params(
            {
                "policy": "torchscript",
                "policy_file": str(actor),
                "obs_command_beta": 0.3,
                "act_scale": [2.0, 2.0],
            },
            get_scenario("NH"),
        )


def test_missing_states_are_bridged_with_the_command_held_and_a_nan_leaves_the_memory(actor):
    """Issue 32 items 8 and 11: one missing state ended the episode's answers (every later step
    was refused), and a NaN state's NaN answer poisoned the memory."""
    beta = 0.4
    pol, ref = CommandMemoryPolicy(actor, beta), CommandMemoryPolicy(actor, beta)
    rng = np.random.default_rng(3)
    xs = rng.normal(size=(5, 2, 6))
    for k in (0, 1):
        u = pol.batch_at(xs[k], k)
        ref.batch_at(xs[k], k)
    nan = xs[2].copy()
    nan[0, 3] = np.nan
    with pytest.raises(ValueError, match="non-finite command .* for step 2; the memory is kept"):
        pol.batch_at(nan, 2)
    assert np.array_equal(pol.last, ref.last) and pol.next_step == 2
    # steps 2 and 3 never answered: the memory follows the command held (step 1's, clipped)
    u4 = pol.batch_at(xs[4], 4)
    held = np.clip(u, -1, 1)
    y = ref.last
    for _ in range(2):
        y = (1 - beta) * y + beta * held
    expect = ref.net_batch(xs[4], y)
    assert np.array_equal(u4, expect) and pol.gaps == 1 and pol.last_gap == (2, 2)
    assert np.all(np.isfinite(pol.last))


def test_a_six_input_actor_is_refused_with_the_expected_observation(tmp_path):
    with pytest.raises(ValueError, match="is a directory; expected a TorchScript actor file"):
        CommandMemoryPolicy(tmp_path, 0.3)
    net = torch.nn.Linear(6, 2)
    torch.jit.script(net).save(str(tmp_path / "p.pt"))
    with pytest.raises(
        ValueError, match=r"does not accept a batch of \[state \(6\), smoothed command \(2\)\]"
    ):
        CommandMemoryPolicy(tmp_path / "p.pt", 0.3)


def test_the_deployed_loop_of_a_memory_policy_is_the_chain_loop_plus_its_memory(tmp_path):
    """An 8-input net that ignores its memory is LQR: its loop with any filter has the stateless
    loop's eigenvalues plus the memory's own modes at 1 - beta."""
    from policy_node.linearise import chain_command_closed_loop, closed_loop, deployed_closed_loop
    from quad_sim.controllers import lqr_policy
    from suppressor_node.filters import Smoother, StateSpace

    sc = get_scenario("NH")
    lqr = lqr_policy(sc)
    lin = torch.nn.Linear(8, 2).double()
    with torch.no_grad():
        lin.weight[:] = torch.tensor(np.hstack([lqr.jacobian(), np.zeros((2, 2))]))
        lin.bias[:] = torch.tensor(lqr(np.zeros(6)))
    torch.jit.script(lin).save(str(tmp_path / "lin.pt"))
    pol = CommandMemoryPolicy(tmp_path / "lin.pt", 0.3)
    for f in (StateSpace.identity(2), Smoother("s", 0.5).state_space(2)):
        a, g = deployed_closed_loop(sc, pol, f)
        b, _ = chain_command_closed_loop(closed_loop(sc, lqr), f)
        want = np.sort_complex(np.concatenate([np.linalg.eigvals(b), [0.7, 0.7]]))
        assert np.allclose(np.sort_complex(np.linalg.eigvals(a)), want, atol=1e-9)
        assert a.shape == (8 + f.a.shape[0],) * 2 and g.shape == (a.shape[0], 2)


def test_a_lost_first_state_of_an_episode_is_bridged_when_the_episode_is_known(actor):
    """A node knows each state's episode: the memory restarts on a new one even when its step 0
    never arrived (without it, every later step of that episode was refused)."""
    pol, fresh = CommandMemoryPolicy(actor, 0.5), CommandMemoryPolicy(actor, 0.5)
    xs = np.random.default_rng(4).normal(size=(4, 1, 6))
    for k in range(3):
        pol.batch_at(xs[k], k, episode=0)
    u = pol.batch_at(xs[3], 1, episode=1)  # episode 1's step 0 lost
    fresh.batch_at(np.zeros((1, 6)), 0)  # an episode started at rest: y_0 follows the held zeros
    y = 0.5 * np.zeros((1, 2))
    assert np.array_equal(u, fresh.net_batch(xs[3], y)) and pol.last_gap == (0, 1)
    with pytest.raises(ValueError, match="in order"):
        pol.batch_at(xs[3], 1, episode=1)  # the same step again: refused, not answered twice
