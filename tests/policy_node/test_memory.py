"""ppo_filtered's deployment: a policy whose memory is the training env's filter state."""

import numpy as np
import pytest
import torch

from policy_node.gym_env import ObservedCommand, PlanarQuadHoverEnv
from policy_node.memory import CommandMemoryPolicy
from policy_node.policies import policy_from_params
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
    with pytest.raises(ValueError, match="needs every step of an episode in order"):
        policy_batch(pol, xs, 2)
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
        a, g = deployed_closed_loop(sc, pol, (f.a, f.b, f.c, f.d))
        b, _ = chain_command_closed_loop(closed_loop(sc, lqr), (f.a, f.b, f.c, f.d))
        want = np.sort_complex(np.concatenate([np.linalg.eigvals(b), [0.7, 0.7]]))
        assert np.allclose(np.sort_complex(np.linalg.eigvals(a)), want, atol=1e-9)
        assert a.shape == (8 + f.a.shape[0],) * 2 and g.shape == (a.shape[0], 2)
