"""The training-time smoothing terms on toy cases (policy_training.smoothing, policy_training.trainers)."""

import numpy as np
import pytest
import torch

from policy_training.smoothing import (
    GRADCAPS_EPS,
    PinkStreams,
    caps_terms,
    gradcaps_term,
    half_squared,
    next_state_pairs,
    state_triplets,
)

T, E = 7, 3
#: Episode starts of a toy rollout buffer: env 0 resets at t = 3, env 1 at t = 1 and t = 5,
#: env 2 never (its first row starts the rollout mid-episode); env 1's state after the rollout
#: starts a new episode too.
STARTS = np.zeros((T, E))
STARTS[3, 0] = STARTS[1, 1] = STARTS[5, 1] = 1.0
LAST_STARTS = np.array([0.0, 1.0, 0.0])


def _toy():
    """Observations that name themselves: [episode id, step in episode, env] per row."""
    obs = np.zeros((T, E, 3))
    last = np.zeros((E, 3))
    for e in range(E):
        ep, k = 0, 0
        for t in range(T + 1):
            if t and (STARTS[t, e] if t < T else LAST_STARTS[e]):
                ep, k = ep + 1, 0
            row = [ep, k, e]
            if t < T:
                obs[t, e] = row
            else:
                last[e] = row
            k += 1
    return obs, last


def test_caps_pairs_never_cross_an_episode_boundary_and_use_the_state_after_the_rollout():
    obs, last = _toy()
    s, s_next = next_state_pairs(obs, STARTS, last, LAST_STARTS)
    assert np.all(s[:, 0] == s_next[:, 0]) and np.all(s[:, 2] == s_next[:, 2])  # same episode, same env
    assert np.all(s_next[:, 1] == s[:, 1] + 1)  # the next step
    # 7 rows x 3 envs, less one pair per reset inside the rollout (3) and env 1's reset after it
    assert len(s) == T * E - 3 - 1
    assert any(np.array_equal(p, last[0]) for p in s_next)  # the last row pairs with last_obs ...
    assert not any(np.array_equal(p, last[1]) for p in s_next)  # ... unless it starts an episode


def test_grad_caps_triplets_lie_in_one_episode():
    obs, last = _toy()
    a, b, c = state_triplets(obs, STARTS, last, LAST_STARTS)
    assert len(a) > 0
    assert np.all((a[:, 0] == b[:, 0]) & (b[:, 0] == c[:, 0]) & (a[:, 2] == c[:, 2]))
    assert np.all((b[:, 1] == a[:, 1] + 1) & (c[:, 1] == b[:, 1] + 1))
    # every (t-1, t, t+1) inside one env's episode and the rollout, counted by hand
    expected = 0
    for e in range(E):
        seg = [0] + [t for t in range(1, T + 1) if (STARTS[t, e] if t < T else LAST_STARTS[e])] + [T + 1]
        expected += sum(max(0, min(hi, T + 1) - lo - 2) for lo, hi in zip(seg[:-1], seg[1:], strict=True))
    assert len(a) == expected


def test_caps_temporal_term_is_half_the_squared_step():
    s = torch.tensor([[0.0, 1.0], [2.0, 2.0]])
    s_next = torch.tensor([[1.0, 1.0], [2.0, 5.0]])
    lt, _ = caps_terms(lambda x: x, s, s_next, torch.zeros(2))
    assert lt.item() == pytest.approx(0.5 * (1.0 + 9.0) / 2)


def test_caps_spatial_term_uses_one_sigma_per_state_dimension():
    sigma = torch.tensor([0.1, 0.0, 2.0])
    s = torch.zeros(200_000, 3)
    gen = torch.Generator().manual_seed(0)
    for axis in range(3):  # pi picks one state dimension: the term is 0.5 sigma_axis^2
        _, ls = caps_terms(lambda x, a=axis: x[:, a : a + 1], s, s, sigma, gen)
        assert ls.item() == pytest.approx(0.5 * sigma[axis].item() ** 2, rel=0.02, abs=1e-12)


def test_grad_caps_is_normalised_by_the_displacement_and_its_weight_carries_no_gradient():
    # a_{t-1}, a_t, a_{t+1} of one axis: second difference 2 a_t - a_{t+1} - a_{t-1}
    w = torch.tensor([0.3], requires_grad=True)

    def pi(x):
        return x * w

    s_prev, s, s_next = torch.tensor([[0.0]]), torch.tensor([[2.0]]), torch.tensor([[1.0]])
    term = gradcaps_term(pi, s_prev, s, s_next)
    d2 = 2 * 0.6 - 0.3 - 0.0
    weight = np.tanh(1.0 / (0.3 - 0.0 + GRADCAPS_EPS) ** 2)
    assert term.item() == pytest.approx(0.5 * d2**2 * weight)
    term.backward()  # the weight is stopped: the gradient of 0.5 weight d2^2 with the weight constant
    assert w.grad.item() == pytest.approx(weight * d2 * (2 * 2.0 - 1.0 - 0.0))
    # scale invariance: a large displacement divides the second difference by it
    big = gradcaps_term(lambda x: 1000.0 * x, s_prev, s, s_next).item()
    small = gradcaps_term(lambda x: 100.0 * x, s_prev, s, s_next).item()
    assert big == pytest.approx(small, rel=1e-3)
    assert half_squared(torch.ones(4, 2), torch.zeros(4, 2)).item() == 1.0


def test_pink_streams_differ_between_envs_restart_per_env_and_are_seeded():
    a, b = PinkStreams(3, 2, 200, seed=1), PinkStreams(3, 2, 200, seed=1)
    xa = np.stack([a.sample() for _ in range(50)])  # (50, envs, dims)
    assert np.array_equal(xa, np.stack([b.sample() for _ in range(50)]))  # seeded
    assert not np.allclose(xa[:, 0], xa[:, 1]) and not np.allclose(xa[:, 1], xa[:, 2])
    # pink: strongly correlated from step to step, unlike white noise
    lag1 = np.corrcoef(xa[:-1, 0, 0], xa[1:, 0, 0])[0, 1]
    assert lag1 > 0.5
    before = [p.idx for p in a.processes]
    a.restart(np.array([False, True, False]))
    assert [p.idx for p in a.processes] == [before[0], 0, before[2]]


def test_pink_sac_draws_its_streams_only_in_rollouts(tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv

    from policy_training.gym_env import PlanarQuadHoverEnv
    from policy_training.trainers import PinkSAC

    venv = DummyVecEnv([lambda i=i: PlanarQuadHoverEnv(horizon=30, seed=500 + i) for i in range(2)])
    model = PinkSAC("MlpPolicy", venv, pink_seq_len=30, learning_starts=40, batch_size=16, seed=0,
                    device="cpu", policy_kwargs={"net_arch": [8, 8]})  # fmt: skip
    draws = []
    sample = model.pink.sample

    def counted():
        draws.append(sample())
        return draws[-1]

    model.pink.sample = counted
    model.learn(total_timesteps=200)
    rollout_steps = (model.num_timesteps - 40) // 2  # vec steps after the warm-up
    assert model._n_updates > 0  # SAC's training step ran, on its own Gaussian
    assert len(draws) == rollout_steps
    assert all(not np.allclose(d[0], d[1]) for d in draws)


@pytest.mark.parametrize("method", ["ppo_caps", "ppo_gradcaps"])
def test_the_smoothness_terms_gradient_reaches_the_optimiser_step(method, monkeypatch):
    """Issue 32 item 22: the term is added by patching ``optimizer.zero_grad``; were SB3 to zero
    the gradients elsewhere, the term would be dropped without a word. At the first update's
    gradient clipping (right before the step), the actor's gradient of a run with the term at
    scale 1 and 2 differs from the run without it by d and 2 d (d != 0), the critic's not at all."""
    import copy

    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv

    from policy_training.method_table import method_hyperparams
    from policy_training.models import build_model, make_env

    seen: list[dict[str, torch.Tensor]] = []
    real = torch.nn.utils.clip_grad_norm_

    def record(params, *args, **kwargs):
        params = list(params)
        if not seen[-1]:
            seen[-1].update(
                {str(i): p.grad.detach().clone() for i, p in enumerate(params) if p.grad is not None}
            )
        return real(params, *args, **kwargs)

    monkeypatch.setattr(torch.nn.utils, "clip_grad_norm_", record)

    def first_update(scale: float) -> tuple[dict[str, torch.Tensor], list[str]]:
        hp = copy.deepcopy(method_hyperparams(method))
        hp.update(n_envs=1, n_steps=64, batch_size=32, n_epochs=1)
        sm = hp["smoothing"]
        for k in ("lambda_t", "lambda_s", "weight"):
            if k in sm:
                sm[k] = 10.0 * scale
        torch.manual_seed(0)
        venv = DummyVecEnv([lambda: make_env("nominal_hover", 50, 11, hp)])
        model = build_model(hp, venv, seed=5)
        seen.append({})
        model.learn(total_timesteps=64)
        names = [n for n, _ in model.policy.named_parameters()]
        return seen[-1], names

    g0, names = first_update(0.0)
    g1, _ = first_update(1.0)
    g2, _ = first_update(2.0)
    actor = [str(i) for i, n in enumerate(names) if "policy_net" in n or n.startswith("action_net")]
    critic = [str(i) for i, n in enumerate(names) if "value_net" in n]
    assert actor and critic
    d1 = torch.cat([(g1[k] - g0[k]).flatten() for k in actor])
    d2 = torch.cat([(g2[k] - g0[k]).flatten() for k in actor])
    assert d1.norm() > 1e-6 and torch.allclose(d2, 2 * d1, rtol=1e-4, atol=1e-7)
    assert all(torch.equal(g1[k], g0[k]) for k in critic)
