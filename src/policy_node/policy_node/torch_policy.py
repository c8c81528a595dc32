"""Trained-policy core, no rclpy: load a TorchScript actor, run it deterministically, and give
its Jacobian by autograd. The runtime needs torch only (no RL library).

The actor maps a state ``(6,)`` (or a batch ``(N, 6)``) to the mean action ``(2,)``; it runs in
float64 on one thread, so the node and the reference runner compute the same bits.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from policy_node.errors import error_reason, finite_at_zero
from policy_node.policy_files import PolicyFileError  # noqa: F401  (one error type for every format)
from quad_sim.model import ACTION_DIM, STATE_DIM


def load_actor(path: str | Path, n_inputs: int, inputs: str, batch: str) -> torch.nn.Module:
    """A TorchScript actor mapping ``(N, n_inputs)`` to ``(N, 2)`` rotor commands, in float64 and
    eval mode; PolicyFileError naming the file and what was expected (``inputs`` names the
    observations, e.g. "6-dim states [x, z, theta, vx, vz, omega]", ``batch`` one batch of them,
    e.g. "state batch")."""
    torch.set_num_threads(1)
    path = Path(path)
    if path.is_dir():
        raise PolicyFileError(
            f"policy_file {str(path)!r} is a directory; expected a TorchScript actor file (.pt)"
        )
    if not path.is_file():
        raise PolicyFileError(f"policy_file {str(path)!r} does not exist; expected a TorchScript actor (.pt)")
    try:
        module = torch.jit.load(str(path), map_location="cpu")
    except Exception as exc:  # torch raises RuntimeError, ValueError, ... for bad archives
        raise PolicyFileError(
            f"policy_file {str(path)!r} is not a TorchScript module: {str(exc).splitlines()[0]}"
        ) from exc
    module = module.double().eval()
    try:
        with torch.no_grad():
            out = module(torch.zeros(1, n_inputs, dtype=torch.float64))
    except Exception as exc:
        raise PolicyFileError(
            f"policy_file {str(path)!r} does not accept a batch of {inputs}: {error_reason(exc)}"
            + _memory_hint(module, n_inputs)
        ) from exc
    if not isinstance(out, torch.Tensor) or tuple(out.shape) != (1, ACTION_DIM):
        shape = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
        raise PolicyFileError(
            f"policy_file {str(path)!r} maps a (1, {n_inputs}) {batch} to {shape}; "
            f"expected (1, {ACTION_DIM}) rotor commands"
        )
    reason = finite_at_zero(f"policy_file {str(path)!r}", out.numpy())
    if reason is not None:
        raise PolicyFileError(reason)
    return module


def _memory_hint(module: torch.nn.Module, n_inputs: int) -> str:
    """What to set when a state-only load meets an actor that takes the smoothed command too
    (a ``ppo_filtered`` actor run without ``obs_command_beta``)."""
    if n_inputs != STATE_DIM:
        return ""
    try:
        with torch.no_grad():
            module(torch.zeros(1, STATE_DIM + ACTION_DIM, dtype=torch.float64))
    except Exception:
        return ""
    return (
        f"; it takes {STATE_DIM + ACTION_DIM} inputs, the state and the smoothed previous command (a "
        "ppo_filtered actor): run it with obs_command_beta, the beta of its config.json policy_params"
    )


class TorchPolicy:
    """Deterministic TorchScript policy: ``u = actor(x)``."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        states = f"{STATE_DIM}-dim states [x, z, theta, vx, vz, omega]"
        self.module = load_actor(self.path, STATE_DIM, states, "state batch")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            t = torch.as_tensor(np.asarray(x, dtype=np.float64).reshape(1, STATE_DIM))
            return self.module(t).numpy().reshape(ACTION_DIM).astype(float)

    def batch(self, xs: np.ndarray) -> np.ndarray:
        """Actions for a batch of states ``(N, 6)`` -> ``(N, 2)``."""
        with torch.no_grad():
            return self.module(torch.as_tensor(np.asarray(xs, dtype=np.float64))).numpy()

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """du/dx at ``x`` by autograd, ``(2, 6)``."""
        t = torch.as_tensor(np.asarray(x, dtype=np.float64).reshape(STATE_DIM))
        jac = torch.autograd.functional.jacobian(
            lambda z: self.module(z.reshape(1, STATE_DIM)).reshape(ACTION_DIM), t
        )
        return jac.numpy()
