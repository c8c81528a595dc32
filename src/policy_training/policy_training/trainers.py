"""The smoothing trainers over stable-baselines3: PPO with CAPS or Grad-CAPS in the actor loss
(:class:`SmoothPPO`), SAC with per-env pink exploration noise (:class:`PinkSAC`), and the SAC
actor's deterministic action as a module (exported by :func:`policy_training.train.export_actor`).
Needs the development extra.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO, SAC
from torch import nn

from policy_training.smoothing import PinkStreams, caps_terms, gradcaps_term, next_state_pairs, state_triplets


def mean_action(policy: Any, obs: torch.Tensor) -> torch.Tensor:
    """The deterministic mean action of an SB3 ActorCriticPolicy, with gradient."""
    features = policy.extract_features(obs, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


class SmoothPPO(PPO):
    """PPO whose actor loss carries a smoothness term: ``caps`` (``lambda_T L_T + lambda_S L_S``)
    or ``gradcaps`` (``weight * L_G``).

    The pairs (triplets) come from the rollout in time order, before SB3 shuffles it, and never
    cross a reset (:func:`policy_training.smoothing.next_state_pairs`). At every minibatch update a
    batch of them, as large as the PPO minibatch, is drawn and the term's gradient is added to
    the PPO loss's before the gradient clipping and the step: the update of ``loss + term``."""

    def __init__(self, *args: Any, smoothing: dict[str, Any], **kwargs: Any) -> None:
        self.smoothing = dict(smoothing)
        self.term_log: list[dict[str, float]] = []
        super().__init__(*args, **kwargs)
        self._term_rng = np.random.default_rng(int(self.seed or 0) + 7_000_001)
        self._term_gen = torch.Generator().manual_seed(int(self.seed or 0) + 7_000_003)

    def _rollout_samples(self) -> tuple[torch.Tensor, ...]:
        buf = self.rollout_buffer
        parts = (buf.observations, buf.episode_starts, self._last_obs, self._last_episode_starts)
        if self.smoothing["kind"] == "caps":
            rows = next_state_pairs(*parts)
        else:
            rows = state_triplets(*parts)
        return tuple(torch.as_tensor(r, dtype=torch.float32) for r in rows)

    def _term(self, rows: tuple[torch.Tensor, ...]) -> tuple[torch.Tensor, dict[str, float]]:
        n = len(rows[0])
        idx = torch.as_tensor(self._term_rng.integers(0, n, size=min(n, self.batch_size)))
        batch = [r[idx] for r in rows]
        sm = self.smoothing

        def pi(s: torch.Tensor) -> torch.Tensor:
            return mean_action(self.policy, s)

        if sm["kind"] == "caps":
            sigma = torch.as_tensor(sm["sigma"], dtype=torch.float32)
            lt, ls = caps_terms(pi, batch[0], batch[1], sigma, self._term_gen, sm.get("reduce", "sum"))
            term = sm["lambda_t"] * lt + sm["lambda_s"] * ls
            parts = {"temporal": sm["lambda_t"] * lt.item(), "spatial": sm["lambda_s"] * ls.item()}
            return term, parts
        lg = gradcaps_term(pi, *batch, reduce=sm.get("reduce", "sum"))
        return sm["weight"] * lg, {"second_difference": sm["weight"] * lg.item()}

    def train(self) -> None:
        rows = self._rollout_samples()  # before super().train() flattens and shuffles the buffer
        opt = self.policy.optimizer
        zero_grad = opt.zero_grad
        logged: list[dict[str, float]] = []

        def zero_grad_then_term(set_to_none: bool = True) -> None:
            zero_grad(set_to_none=set_to_none)
            if len(rows[0]):
                term, parts = self._term(rows)
                term.backward()
                logged.append(parts)

        opt.zero_grad = zero_grad_then_term  # type: ignore[method-assign]
        try:
            super().train()
        finally:
            del opt.zero_grad  # the optimiser's own method again
        if logged:
            entry = {k: float(np.mean([p[k] for p in logged])) for k in logged[0]}
            entry["policy_gradient_loss_abs"] = abs(
                float(self.logger.name_to_value.get("train/policy_gradient_loss", np.nan))
            )
            entry["pairs"] = float(len(rows[0]))
            self.term_log.append(entry)


class PinkSAC(SAC):
    """SAC whose rollouts explore with pink noise: ``a = tanh(mu + std * eps)``, ``eps`` from each
    env's own pink stream (:class:`policy_training.smoothing.PinkStreams`), restarted at its episode
    end. The training step is SAC's own (its Gaussian reparameterisation); it never draws from
    the streams."""

    def __init__(self, *args: Any, pink_seq_len: int, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        dim = int(np.prod(self.action_space.shape))
        self.pink = PinkStreams(self.n_envs, dim, pink_seq_len, int(self.seed or 0) + 9_000_001)

    def _sample_action(
        self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        if self.num_timesteps < learning_starts:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        obs, _ = self.policy.obs_to_tensor(self._last_obs)
        with torch.no_grad():
            mean, log_std, _ = self.actor.get_action_dist_params(obs)
            eps = torch.as_tensor(self.pink.sample(), dtype=mean.dtype)
            scaled = torch.tanh(mean + log_std.exp() * eps).numpy()
        return self.policy.unscale_action(scaled), scaled

    def _store_transition(self, replay_buffer: Any, buffer_action: Any, new_obs: Any, reward: Any,
                          dones: np.ndarray, infos: Any) -> None:  # fmt: skip
        self.pink.restart(dones)
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)


class SACActor(nn.Module):
    """SAC's deterministic action: ``tanh(mu(latent_pi(x)))``."""

    def __init__(self, latent_pi: nn.Module, mu: nn.Module) -> None:
        super().__init__()
        self.latent_pi = latent_pi
        self.mu = mu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.mu(self.latent_pi(x)))
