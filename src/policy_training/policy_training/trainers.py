"""The smoothing trainers over stable-baselines3: PPO with CAPS, Grad-CAPS, ASAP or L2C2 in its loss
(:class:`SmoothPPO`), SAC with per-env pink exploration noise (:class:`PinkSAC`), and the SAC
actor's deterministic action as a module (exported by :func:`policy_training.train.export_actor`).
Needs the development extra.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.vec_env import VecEnvWrapper
from torch import nn

from policy_training.grad_share import GradientShare
from policy_training.smoothing import (
    PinkStreams,
    asap_terms,
    caps_terms,
    gradcaps_term,
    l2c2_term,
    next_state_pairs,
    state_triplets,
)


def actor_latent(policy: Any, obs: torch.Tensor) -> torch.Tensor:
    """The actor's latent of an SB3 ActorCriticPolicy (what its mean layer and ASAP's predictor
    head read), with gradient."""
    features = policy.extract_features(obs, policy.pi_features_extractor)
    return policy.mlp_extractor.forward_actor(features)


def mean_action(policy: Any, obs: torch.Tensor) -> torch.Tensor:
    """The deterministic mean action of an SB3 ActorCriticPolicy, with gradient."""
    return policy.action_net(actor_latent(policy, obs))


class SmoothPPO(PPO):
    """PPO whose actor loss carries a smoothness term: ``caps`` (``lambda_T L_T + lambda_S L_S``),
    ``gradcaps`` (``weight * L_G``), ``asap`` (``lambda_T L_G + lambda_S L_S + lambda_P L_P`` with a
    predictor head) or ``l2c2`` (its policy and value terms).

    The pairs (triplets) come from the rollout in time order, before SB3 shuffles it, and never
    cross a reset (:func:`policy_training.smoothing.next_state_pairs`). At every minibatch update a
    batch of them, as large as the PPO minibatch, is drawn and the term's gradient is added to
    the PPO loss's before the gradient clipping and the step: the update of ``loss + term``. The
    term's share of the actor's gradient is measured on the way (:class:`GradientShare`).

    ASAP's predictor head ``pi_P`` is a linear layer on the actor's latent (ASAP's PPO code), a
    submodule of the policy while training (so clipped and stepped with it); :meth:`strip_heads`
    takes it off before the save, so ``policy.zip`` is a plain SB3 policy."""

    def __init__(self, *args: Any, smoothing: dict[str, Any], **kwargs: Any) -> None:
        self.smoothing = dict(smoothing)
        self.term_log: list[dict[str, float]] = []
        super().__init__(*args, **kwargs)
        self._term_rng = np.random.default_rng(int(self.seed or 0) + 7_000_001)
        self._term_gen = torch.Generator().manual_seed(int(self.seed or 0) + 7_000_003)
        if self.smoothing["kind"] == "asap":
            self._add_predictor_head()
        self._share = GradientShare(actor_parameters(self.policy))

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "term_log", "_term_rng", "_term_gen", "_share"]

    def _add_predictor_head(self) -> None:
        policy = self.policy
        latent = policy.mlp_extractor.latent_dim_pi
        policy.add_module("next_action_net", nn.Linear(latent, policy.action_dist.action_dim))
        policy.optimizer = policy.optimizer_class(
            policy.parameters(), lr=self.lr_schedule(1), **policy.optimizer_kwargs
        )

    def strip_heads(self) -> nn.Module | None:
        """Take the training-only predictor head off the policy (returned), keeping the
        optimiser's state of every other parameter; None when there is none."""
        policy = self.policy
        head = getattr(policy, "next_action_net", None)
        if head is None:
            return None
        self._share.remove()
        del policy.next_action_net
        old = policy.optimizer
        keep = len(list(policy.parameters()))
        state = old.state_dict()
        policy.optimizer = policy.optimizer_class(policy.parameters(), lr=old.param_groups[0]["lr"],
                                                  **policy.optimizer_kwargs)  # fmt: skip
        state["state"] = {i: v for i, v in state["state"].items() if i < keep}
        state["param_groups"][0]["params"] = list(range(keep))
        policy.optimizer.load_state_dict(state)
        return head

    def _rollout_samples(self) -> tuple[torch.Tensor, ...]:
        buf = self.rollout_buffer
        parts = (buf.observations, buf.episode_starts, self._last_obs, self._last_episode_starts)
        if self.smoothing["kind"] in ("caps", "l2c2"):
            rows = next_state_pairs(*parts)
        else:
            rows = state_triplets(*parts)
        return tuple(torch.as_tensor(r, dtype=torch.float32) for r in rows)

    def _term(self, rows: tuple[torch.Tensor, ...]) -> tuple[torch.Tensor, dict[str, float]]:
        n = len(rows[0])
        idx = torch.as_tensor(self._term_rng.integers(0, n, size=min(n, self.batch_size)))
        batch = [r[idx] for r in rows]
        sm = self.smoothing
        reduce = sm.get("reduce", "sum")

        def pi(s: torch.Tensor) -> torch.Tensor:
            return mean_action(self.policy, s)

        if sm["kind"] == "caps":
            sigma = torch.as_tensor(sm["sigma"], dtype=torch.float32)
            lt, ls = caps_terms(pi, batch[0], batch[1], sigma, self._term_gen, reduce)
            term = sm["lambda_t"] * lt + sm["lambda_s"] * ls
            return term, {"temporal": sm["lambda_t"] * lt.item(), "spatial": sm["lambda_s"] * ls.item()}
        if sm["kind"] == "l2c2":
            term, parts = l2c2_term(
                pi, self.policy.predict_values, self.policy.log_std.exp(), batch[0], batch[1],
                sm["lambda_u"], sm["lambda_d"], sm["sigma"], sm["beta"], self._term_gen,
            )  # fmt: skip
            return term, parts
        if sm["kind"] == "asap":
            lg = gradcaps_term(pi, *batch, reduce=reduce)
            ls, lp = asap_terms(pi, lambda s: predicted_action(self.policy, s), batch[0], batch[1], reduce)
            term = sm["lambda_t"] * lg + sm["lambda_s"] * ls + sm["lambda_p"] * lp
            parts = {"temporal": sm["lambda_t"] * lg.item(), "spatial": sm["lambda_s"] * ls.item()}
            return term, {**parts, "predictor": sm["lambda_p"] * lp.item()}
        lg = gradcaps_term(pi, *batch, reduce=reduce)
        return sm["weight"] * lg, {"second_difference": sm["weight"] * lg.item()}

    def train(self) -> None:
        rows = self._rollout_samples()  # before super().train() flattens and shuffles the buffer
        opt = self.policy.optimizer
        zero_grad = opt.zero_grad
        logged: list[dict[str, float]] = []

        def zero_grad_then_term(set_to_none: bool = True) -> None:
            zero_grad(set_to_none=set_to_none)
            self._share.close()  # the previous minibatch's RL gradient has landed
            if len(rows[0]):
                term, parts = self._term(rows)
                term.backward()
                self._share.term_done()
                logged.append(parts)

        opt.zero_grad = zero_grad_then_term  # type: ignore[method-assign]
        try:
            super().train()
        finally:
            del opt.zero_grad  # the optimiser's own method again
        share = self._share.summary()
        if logged:
            entry = {k: float(np.mean([p[k] for p in logged])) for k in logged[0]}
            entry["policy_gradient_loss_abs"] = abs(
                float(self.logger.name_to_value.get("train/policy_gradient_loss", np.nan))
            )
            entry["pairs"] = float(len(rows[0]))
            self.term_log.append({**entry, **share})


def actor_parameters(policy: Any) -> list[nn.Parameter]:
    """The parameters of the deterministic action ``pi(s)`` (the actor's trunk and mean layer)."""
    return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]


def predicted_action(policy: Any, obs: torch.Tensor) -> torch.Tensor:
    """ASAP's predictor head on the actor's latent: the next action expected from ``obs``."""
    return policy.next_action_net(actor_latent(policy, obs))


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


class ARExploration(VecEnvWrapper):
    """Autoregressive exploration for PPO (Korenkevych et al. 2019, AR(p) noise): the policy's
    Gaussian draw ``a' = mu + sigma_c eps`` becomes ``u = mu + (sigma_c / sigma_Z) X_t`` with
    ``X_t = sum_k phi_k X_{t-k} + sigma_Z eps_t`` (marginal N(0, 1); per env, zeros at an episode
    start), clipped to the env's space. Given the history, ``u`` is ``N(mu + b_t, sigma_c^2)``
    with ``b_t = (sigma_c / sigma_Z) sum_k phi_k X_{t-k}``: SB3's stored ``a'`` and its log
    probability are that conditional density's, the history's offset taken as it was drawn (ARP's
    code recomputes the past noise under the updated network; here it is kept from the rollout).
    The declared action space is :func:`policy_training.gym_env.wide_action_space`, so SB3's
    clip of ``a'`` does not act. :meth:`attach` gives it the policy (its mean and std)."""

    def __init__(self, venv: Any, phi: np.ndarray, sigma_z: float) -> None:
        from policy_training.ar_noise import ARNoise
        from policy_training.gym_env import wide_action_space

        space = venv.action_space
        self.low, self.high = space.low.astype(np.float64), space.high.astype(np.float64)
        super().__init__(venv, action_space=wide_action_space(self.low, self.high))
        self.noise = ARNoise(venv.num_envs, int(space.shape[0]), phi, sigma_z)
        self.policy: Any = None
        self._obs: Any = None

    def attach(self, policy: Any) -> None:
        self.policy = policy

    def reset(self) -> Any:
        self._obs = self.venv.reset()
        self.noise.restart(np.ones(self.num_envs, dtype=bool))
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        with torch.no_grad():
            obs, _ = self.policy.obs_to_tensor(self._obs)
            mu = mean_action(self.policy, obs).numpy().astype(np.float64)
            sigma = self.policy.log_std.exp().numpy().astype(np.float64)
        eps = (np.asarray(actions, dtype=np.float64) - mu) / sigma
        u = mu + sigma / self.noise.sigma_z * self.noise.step(eps)
        self.venv.step_async(np.clip(u, self.low, self.high))

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = obs
        self.noise.restart(dones)
        return obs, rewards, dones, infos


class SACActor(nn.Module):
    """SAC's deterministic action: ``tanh(mu(latent_pi(x)))``."""

    def __init__(self, latent_pi: nn.Module, mu: nn.Module) -> None:
        super().__init__()
        self.latent_pi = latent_pi
        self.mu = mu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.mu(self.latent_pi(x)))
