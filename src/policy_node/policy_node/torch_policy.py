"""Trained-policy core, no rclpy: load a TorchScript actor, run it deterministically, and give
its Jacobian by autograd. The runtime needs torch only (no RL library).

The actor maps a state ``(6,)`` (or a batch ``(N, 6)``) to the mean action ``(2,)``; it runs in
float64 on one thread, so the node and the reference runner compute the same bits.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from policy_node.errors import error_reason
from quad_sim.model import ACTION_DIM, STATE_DIM


class PolicyFileError(ValueError):
    """A policy file cannot be used; the message says what was expected."""


class TorchPolicy:
    """Deterministic TorchScript policy: ``u = actor(x)``."""

    def __init__(self, path: str | Path) -> None:
        torch.set_num_threads(1)
        self.path = Path(path)
        if self.path.is_dir():
            raise PolicyFileError(
                f"policy_file {str(self.path)!r} is a directory; expected a TorchScript actor file (.pt)"
            )
        if not self.path.is_file():
            raise PolicyFileError(
                f"policy_file {str(self.path)!r} does not exist; expected a TorchScript actor (.pt)"
            )
        try:
            module = torch.jit.load(str(self.path), map_location="cpu")
        except Exception as exc:  # torch raises RuntimeError, ValueError, ... for bad archives
            raise PolicyFileError(
                f"policy_file {str(self.path)!r} is not a TorchScript module: {str(exc).splitlines()[0]}"
            ) from exc
        self.module = module.double().eval()
        try:
            with torch.no_grad():
                out = self.module(torch.zeros(1, STATE_DIM, dtype=torch.float64))
        except Exception as exc:
            raise PolicyFileError(
                f"policy_file {str(self.path)!r} does not accept a batch of {STATE_DIM}-dim states "
                f"[x, z, theta, vx, vz, omega]: {error_reason(exc)}"
            ) from exc
        if not isinstance(out, torch.Tensor) or tuple(out.shape) != (1, ACTION_DIM):
            shape = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
            raise PolicyFileError(
                f"policy_file {str(self.path)!r} maps a (1, {STATE_DIM}) state batch to {shape}; "
                f"expected (1, {ACTION_DIM}) rotor commands"
            )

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
