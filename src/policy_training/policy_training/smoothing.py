"""Training-time smoothing terms (CAPS, Grad-CAPS, ASAP, L2C2) and per-env pink exploration
noise: the pure pieces of the smoothing trainers in :mod:`policy_training.trainers`, tested on toy
cases.

Formulas: ``../shared/SMOOTHING_METHODS.md`` and ``SMOOTHING_BENCHMARKS.md`` (Mysore et al. 2021;
Lee et al. 2024; Kwak & Hwang 2026; Kobayashi 2022; Eberhard et al. 2023). ``pi`` is always the
deterministic mean action of the actor.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

#: Grad-CAPS's displacement floor: ``tanh(1 / (a_{t+1} - a_{t-1} + eps)^2)`` (its public form).
GRADCAPS_EPS = 1e-4


def next_state_pairs(
    obs: np.ndarray, episode_starts: np.ndarray, last_obs: np.ndarray, last_episode_starts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(s_t, s_{t+1})`` of one PPO rollout, in time order per env, never across a reset.

    ``obs`` ``(T, E, d)`` and ``episode_starts`` ``(T, E)`` as SB3's rollout buffer holds them
    before it is shuffled (``episode_starts[t]``: ``obs[t]`` is the first state of an episode);
    ``last_obs``/``last_episode_starts`` the state after the rollout. A pair whose second state
    starts an episode (a termination or a truncation was reset in between) is dropped."""
    nxt = np.concatenate([obs[1:], last_obs[None]], axis=0)
    nxt_start = np.concatenate([episode_starts[1:], last_episode_starts[None]], axis=0).astype(bool)
    keep = ~nxt_start
    return obs[keep], nxt[keep]


def state_triplets(
    obs: np.ndarray, episode_starts: np.ndarray, last_obs: np.ndarray, last_episode_starts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(s_{t-1}, s_t, s_{t+1})`` of one rollout, all three in one episode (Grad-CAPS)."""
    full = np.concatenate([obs, last_obs[None]], axis=0)
    starts = np.concatenate([episode_starts, last_episode_starts[None]], axis=0).astype(bool)
    keep = ~starts[1:-1] & ~starts[2:]  # s_t continues s_{t-1}; s_{t+1} continues s_t
    return full[:-2][keep], full[1:-1][keep], full[2:][keep]


def _over_axes(x: torch.Tensor, reduce: str) -> torch.Tensor:
    """``x`` per sample and action axis, summed (``sum``) or averaged (``mean``: 0.5 MSE, as the
    field's benchmark code writes every loss) over the axes, then averaged over the samples."""
    return (x.sum(dim=-1) if reduce == "sum" else x.mean(dim=-1)).mean()


def half_squared(a: torch.Tensor, b: torch.Tensor, reduce: str = "sum") -> torch.Tensor:
    """CAPS's distance ``D``: half the squared error, summed (or averaged, ``reduce``) over the
    action axes, averaged over the samples."""
    return _over_axes(0.5 * (a - b) ** 2, reduce)


def caps_terms(
    pi: Callable[[torch.Tensor], torch.Tensor],
    s: torch.Tensor,
    s_next: torch.Tensor,
    sigma: torch.Tensor,
    generator: torch.Generator | None = None,
    reduce: str = "sum",
) -> tuple[torch.Tensor, torch.Tensor]:
    """CAPS's temporal ``D(pi(s_t), pi(s_{t+1}))`` and spatial ``D(pi(s), pi(s~))`` with
    ``s~ = s + sigma * N(0, 1)``, ``sigma`` one value per state dimension (or one for all)."""
    a = pi(s)
    s_tilde = s + sigma * torch.randn(s.shape, generator=generator, dtype=s.dtype)
    return half_squared(a, pi(s_next), reduce), half_squared(a, pi(s_tilde), reduce)


def gradcaps_term(
    pi: Callable[[torch.Tensor], torch.Tensor],
    s_prev: torch.Tensor,
    s: torch.Tensor,
    s_next: torch.Tensor,
    reduce: str = "sum",
) -> torch.Tensor:
    """Grad-CAPS: ``0.5 (2 pi(s_t) - pi(s_{t+1}) - pi(s_{t-1}))^2`` weighted per axis by
    ``stopgrad(tanh(1 / (a_{t+1} - a_{t-1} + eps)^2))`` (the displacement normalisation: a large
    move between the neighbours is not penalised), summed (or averaged, ``reduce``) over the axes,
    averaged over the samples."""
    a_prev, a, a_next = pi(s_prev), pi(s), pi(s_next)
    d2 = 2.0 * a - a_next - a_prev
    weight = torch.tanh(1.0 / (a_next - a_prev + GRADCAPS_EPS) ** 2).detach()
    return _over_axes(0.5 * d2**2 * weight, reduce)


def asap_terms(
    pi: Callable[[torch.Tensor], torch.Tensor],
    predict: Callable[[torch.Tensor], torch.Tensor],
    s_prev: torch.Tensor,
    s: torch.Tensor,
    reduce: str = "mean",
) -> tuple[torch.Tensor, torch.Tensor]:
    """ASAP's spatial and predictor terms on time-ordered pairs ``(s_{t-1}, s_t)``:
    ``L_S = D(pi(s_t), stopgrad(pi_P(s_{t-1})))`` pulls the action towards what the predictor head
    expected from the previous state, ``L_P = D(pi_P(s_{t-1}), stopgrad(pi(s_t)))`` trains the
    head; ``D`` half the squared error (ASAP's ``0.5 MSE``). Its temporal term is Grad-CAPS's."""
    a, a_hat = pi(s), predict(s_prev)
    return half_squared(a, a_hat.detach(), reduce), half_squared(a_hat, a.detach(), reduce)


def l2c2_eps(lambda_u: float, lambda_d: float, sigma: float) -> float:
    """L2C2's floor ``eps = sigma lambda_D / (lambda_U - sigma lambda_D)`` (lambda_U > sigma lambda_D)."""
    if lambda_u <= sigma * lambda_d:
        raise ValueError(
            f"L2C2 needs lambda_U > sigma * lambda_D; got lambda_U {lambda_u}, sigma {sigma}, "
            f"lambda_D {lambda_d}"
        )
    return sigma * lambda_d / (lambda_u - sigma * lambda_d)


def gaussian_hellinger_sq(mu_a: torch.Tensor, mu_b: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """Squared Hellinger distance of two diagonal Gaussians with one std (SB3's state-independent
    one): ``1 - exp(-sum_j (mu_a - mu_b)_j^2 / (8 std_j^2))``, one value per sample. It is the
    expectation ASAP's L2C2 estimates by Monte Carlo (``1 - E_p sqrt(q / p)``, 4 draws)."""
    return 1.0 - torch.exp(-(((mu_a - mu_b) / std) ** 2).sum(dim=-1) / 8.0)


def l2c2_term(
    pi: Callable[[torch.Tensor], torch.Tensor],
    value: Callable[[torch.Tensor], torch.Tensor],
    std: torch.Tensor,
    s: torch.Tensor,
    s_next: torch.Tensor,
    lambda_u: float,
    lambda_d: float,
    sigma: float,
    beta: float,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """L2C2 (Kobayashi 2022, as ASAP's code writes it) on time-ordered pairs ``(s_t, s_{t+1})``:
    ``s~ = s + (s' - s) u``, ``u ~ U(-w, w)`` per value (``w = sigma + (sigma - 1) eps``),
    ``d = ||u||_inf + eps``; the mean over samples of ``(eps lambda_U / d) H^2(pi(.|s), pi(.|s~))``
    plus ``(beta eps lambda_U / d^2) |V(s) - V(s~)| / 2``. Returns the term and its two parts."""
    eps = l2c2_eps(lambda_u, lambda_d, sigma)
    width = sigma + (sigma - 1.0) * eps
    u = (torch.rand(s.shape, generator=generator, dtype=s.dtype) * 2.0 - 1.0) * width
    s_bar = s + (s_next - s) * u
    d = u.abs().amax(dim=-1) + eps
    lambda_pi = eps * lambda_u / d
    policy_part = lambda_pi * gaussian_hellinger_sq(pi(s), pi(s_bar), std)
    value_part = beta * lambda_pi / d * (value(s) - value(s_bar)).abs().squeeze(-1) / 2.0
    p, v = policy_part.mean(), value_part.mean()
    return p + v, {"policy": p.item(), "value": v.item()}


class PinkStreams:
    """One pink-noise (1/f, beta 1) process per env, each with its own generator, restarted at
    its env's episode start: the exploration noise of ``sac_pink`` (``pink.ColoredNoiseProcess``,
    sequence length = the episode length). Drawn only by rollouts, never by a training step."""

    def __init__(self, n_envs: int, action_dim: int, seq_len: int, seed: int) -> None:
        import pink

        seeds = np.random.SeedSequence(seed).spawn(n_envs)
        self.processes = [
            pink.ColoredNoiseProcess(beta=1.0, size=(action_dim, seq_len), rng=np.random.default_rng(s))
            for s in seeds
        ]

    def sample(self) -> np.ndarray:
        """The next noise vector of every env, ``(n_envs, action_dim)``."""
        return np.stack([p.sample() for p in self.processes])

    def restart(self, done: np.ndarray) -> None:
        """A new sequence for every env whose episode just ended."""
        for p, d in zip(self.processes, done, strict=True):
            if d:
                p.reset()
