"""A policy that observes its own smoothed past commands: the deployment side of ``ppo_filtered``
(PPO trained with the suppressor's smoother inside the env and the filter's output in the
observation). No rclpy.

The network maps ``[x_t (6), y_{t-1} (2)]`` to ``u_t``; ``y`` is the suppressor's smoother
(:class:`suppressor_node.filters.Smoother`, the same recursion) at the training beta over the
policy's own commands clipped to the plant's range, as the training env applied them:
``y_{-1} = 0`` (hover), ``y_0 = clip(u_0)``, ``y_t = (1 - beta) y_{t-1} + beta clip(u_t)``. It
restarts at every episode's step 0. The policy does not see the deployment's noise or filter:
it carries the model of the filter it was trained with (what a deployed copy can know).

States missing within an episode (a realtime plant steps on, holding its last command) are
bridged: the memory advances over each missed step with the last command held, as the plant
applied it, and the gap is counted (``gaps``, ``last_gap``); a repeated or earlier step, or a
batch of another size, is refused. A non-finite answer is refused and leaves the memory as it was.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from quad_sim.model import ACTION_DIM, STATE_DIM
from suppressor_node.filters import Smoother

#: Observation of a memory policy: the state, then the smoothed previous command.
OBS_DIM = STATE_DIM + ACTION_DIM


class CommandMemoryPolicy:
    """``u_t = net([x_t, y_{t-1}])`` for a batch of rollouts that start together (a fleet batch)
    or one vehicle; :meth:`batch_at` needs the step (step 0 restarts the memory)."""

    format = "torchscript"

    def __init__(self, path: str | Path, beta: float, low: float = -1.0, high: float = 1.0) -> None:
        from policy_node.torch_policy import load_actor

        self.path = Path(path)
        self.beta = float(beta)
        self.low, self.high = float(low), float(high)
        self.memory = Smoother("obs_command_beta", self.beta)  # refuses a beta outside (0, 1] by name
        inputs = f"[state (6), smoothed command (2)] observations (obs_command_beta={self.beta})"
        self.module = load_actor(self.path, OBS_DIM, inputs, "observation batch")
        self.last = np.zeros((0, ACTION_DIM))
        self.held = np.zeros((0, ACTION_DIM))  # the last command answered, clipped (what a plant holds)
        self.next_step = 0
        self.episode: int | None = None
        self.gaps = 0
        self.last_gap: tuple[int, int] | None = None  # (first missing step, steps missed)

    def _start(self, n: int, episode: int | None) -> None:
        """An episode starts: the memory at rest (``y_{-1} = 0``), nothing answered yet."""
        self.memory.reset()
        self.last = np.zeros((n, ACTION_DIM))
        self.held = np.zeros((n, ACTION_DIM))
        self.next_step = 0
        self.episode = episode

    def _observation(self, xs: np.ndarray, step: int) -> np.ndarray:
        if step < self.next_step or len(xs) != len(self.last):
            raise ValueError(
                f"memory policy asked for step {step} of {len(xs)} rollouts after step "
                f"{self.next_step - 1} of {len(self.last)}: it needs the steps of an episode in order, "
                "from step 0, for one batch size"
            )
        if step > self.next_step:  # states missed: the memory follows the command held meanwhile
            for _ in range(step - self.next_step):
                self.last = self.memory(self.held)
            self.gaps += 1
            self.last_gap = (self.next_step, step - self.next_step)
        return np.concatenate([xs, self.last], axis=1)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Refused: the memory needs the step (:func:`quad_sim.controllers.policy_command`)."""
        raise ValueError("a policy with a command memory needs the step of each state (policy_command)")

    def batch_at(self, xs: np.ndarray, step: int, episode: int | None = None) -> np.ndarray:
        """Commands ``(N, 2)`` for the states ``(N, 6)`` of ``step``; advances the memory. Step 0
        starts an episode, and so does a new ``episode`` (None: not known)."""
        xs = np.asarray(xs, dtype=float).reshape(-1, STATE_DIM)
        if int(step) == 0 or (episode is not None and episode != self.episode):
            self._start(len(xs), episode)
        saved = (self.memory.state, self.last, self.held, self.next_step)  # (arrays replaced, never written)
        obs = self._observation(xs, int(step))
        with torch.no_grad():
            u = self.module(torch.as_tensor(obs)).numpy()
        if not np.all(np.isfinite(u)):
            self.memory.state, self.last, self.held, self.next_step = saved
            raise ValueError(f"non-finite command {u.tolist()} for step {step}; the memory is kept as it was")
        self.held = np.clip(u, self.low, self.high)
        self.last = self.memory(self.held)
        self.next_step = int(step) + 1
        return u

    def memory_trace(self, u: np.ndarray) -> np.ndarray:
        """The memory ``y_{t-1}`` the policy observed at each step of rollouts whose commands
        were ``u`` ``(E, T, 2)`` (a bag's ``u_pi``): the same recursion as :meth:`batch_at`."""
        sm, y = Smoother("memory", self.beta), np.zeros_like(u)
        for t in range(1, u.shape[1]):
            y[:, t] = sm(np.clip(u[:, t - 1], self.low, self.high))
        return y

    def jacobians(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``du/dx`` (2x6) and ``du/dy`` (2x2) of the network at ``[x, y]`` by autograd."""
        z = torch.as_tensor(np.concatenate([np.asarray(x, float), np.asarray(y, float)]).reshape(OBS_DIM))
        jac = torch.autograd.functional.jacobian(lambda v: self.module(v.reshape(1, OBS_DIM)).reshape(2), z)
        j = jac.numpy()
        return j[:, :STATE_DIM], j[:, STATE_DIM:]

    def net_batch(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """The network's answers ``(N, 2)`` at ``[xs, ys]`` ``(N, 6)``, ``(N, 2)`` (no memory update)."""
        obs = np.concatenate([np.asarray(xs, float), np.asarray(ys, float)], axis=1)
        with torch.no_grad():
            return self.module(torch.as_tensor(obs)).numpy()

    def net(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The network's answer at ``[x, y]`` (no memory update)."""
        obs = np.concatenate([np.asarray(x, float), np.asarray(y, float)]).reshape(1, OBS_DIM)
        with torch.no_grad():
            return self.module(torch.as_tensor(obs)).numpy().reshape(ACTION_DIM)
