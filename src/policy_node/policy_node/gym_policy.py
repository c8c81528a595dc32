"""A policy for a Gymnasium plant, no rclpy: a TorchScript, ONNX or stable-baselines3 file of the
env's observation and action sizes, behind SB3 ``VecNormalize``'s observation statistics when it
was trained with them (``clip((o - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)``, as
``VecNormalize.normalize_obs`` computes it), checked at load with an error naming the file.

A ``vec_normalize.pkl`` (``VecNormalize.save``) is read without running code from it: only its
statistics' classes are rebuilt, as plain records (:func:`read_vecnormalize`).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from policy_node.errors import finite_at_zero
from policy_node.policy_files import JACOBIAN_STEP, PolicyFileError, load_net
from policy_node.sb3_file import _Allowlisted


@dataclass(frozen=True)
class ObsNormalization:
    """SB3 VecNormalize's observation statistics."""

    mean: tuple[float, ...]
    var: tuple[float, ...]
    clip: float = 10.0
    epsilon: float = 1e-8

    def __post_init__(self) -> None:
        m, v = np.asarray(self.mean, dtype=float), np.asarray(self.var, dtype=float)
        if m.shape != v.shape or m.ndim != 1 or not (np.all(np.isfinite(m)) and np.all(np.isfinite(v))):
            raise ValueError(
                f"obs_mean={list(self.mean)!r}, obs_var={list(self.var)!r}: expected two lists of finite "
                "numbers of the same length (the observation's)"
            )
        if np.any(v < 0) or not self.clip > 0 or not self.epsilon >= 0:
            raise ValueError(
                f"obs_var={list(self.var)!r}, obs_clip={self.clip!r}, obs_epsilon={self.epsilon!r}: expected "
                "variances >= 0, a clip > 0 and an epsilon >= 0"
            )

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        mean, var = np.asarray(self.mean), np.asarray(self.var)
        return np.clip((obs - mean) / np.sqrt(var + self.epsilon), -self.clip, self.clip)


class _Record:
    """What a VecNormalize or RunningMeanStd is rebuilt as: its attributes, nothing callable."""

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)


class _StatsUnpickler(_Allowlisted):
    """The allowlist of :mod:`policy_node.sb3_file`, plus VecNormalize and RunningMeanStd as records."""

    RECORDS = {
        ("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"),
        ("stable_baselines3.common.running_mean_std", "RunningMeanStd"),
    }

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in self.RECORDS:
            return _Record
        if (module, name) == ("copyreg", "__newobj__"):
            return lambda cls, *args: cls.__new__(cls, *args)
        return super().find_class(module, name)


def read_vecnormalize(path: str | Path) -> ObsNormalization:
    """The observation statistics of a ``VecNormalize.save`` file; ValueError naming the file."""
    where = f"obs_norm_file {str(path)!r}"
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"{where} cannot be read: {exc.strerror}") from None
    try:
        vn = _StatsUnpickler(io.BytesIO(raw)).load()
        rms = vn.obs_rms
        if not getattr(vn, "norm_obs", True):
            raise ValueError("normalises no observations (norm_obs False): leave obs_norm_file unset")
        return ObsNormalization(
            tuple(np.asarray(rms.mean, dtype=float).ravel()),
            tuple(np.asarray(rms.var, dtype=float).ravel()),
            float(vn.clip_obs),
            float(vn.epsilon),
        )
    except ValueError as exc:
        raise ValueError(f"{where} {exc}") from None
    except Exception as exc:
        raise ValueError(
            f"{where} is no VecNormalize.save file of a Box observation space: {type(exc).__name__}: {exc}"
        ) from None


class GymPolicy:
    """``u = net(normalize(o))`` for observations of ``obs_dim`` values, commands of ``act_dim``;
    unclipped (the plant clips to its action space)."""

    def __init__(
        self,
        path: str | Path,
        fmt: str,
        obs_dim: int,
        act_dim: int,
        norm: ObsNormalization | None = None,
        trusted: bool = False,
        env_id: str = "",
    ) -> None:
        self.path, self.format = Path(path), fmt
        self.obs_dim, self.act_dim, self.norm, self.env_id = int(obs_dim), int(act_dim), norm, env_id
        where = f"policy_file {str(self.path)!r}"
        self.net = load_net(self.path, fmt, trusted)
        env = f" of {env_id}" if env_id else ""
        if self.net.input_size is not None and self.net.input_size != self.obs_dim:
            raise PolicyFileError(
                f"{where} takes observations of {self.net.input_size} values; the env{env} observes "
                f"{self.obs_dim}"
            )
        if norm is not None and len(norm.mean) != self.obs_dim:
            raise PolicyFileError(
                f"observation statistics of {len(norm.mean)} values for the env{env}'s {self.obs_dim}"
            )
        try:
            out = np.asarray(self.net(self._observe(np.zeros((1, self.obs_dim)))), dtype=np.float64)
        except Exception as exc:
            text = str(exc).strip()
            raise PolicyFileError(
                f"{where} does not accept a batch of {self.obs_dim}-value observations (the env{env}'s): "
                f"{text.splitlines()[-1] if text else type(exc).__name__}"
            ) from exc
        if out.shape != (1, self.act_dim):
            raise PolicyFileError(
                f"{where} maps a (1, {self.obs_dim}) observation batch to {out.shape}; expected (1, "
                f"{self.act_dim}) (the env{env}'s action dimension)"
            )
        reason = finite_at_zero(where, out)
        if reason is not None:
            raise PolicyFileError(reason)

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        return self.norm.normalize(obs) if self.norm is not None else obs

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """Commands ``(N, act_dim)`` for observations ``(N, obs_dim)``."""
        obs = np.asarray(obs, dtype=float).reshape(-1, self.obs_dim)
        return np.asarray(self.net(self._observe(obs)), dtype=float).reshape(-1, self.act_dim)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.batch(np.asarray(obs, dtype=float).reshape(1, self.obs_dim))[0]

    def jacobian(self, obs: np.ndarray) -> np.ndarray:
        """du/do at ``obs`` by central differences of step :data:`JACOBIAN_STEP`, ``(act_dim, obs_dim)``."""
        o = np.asarray(obs, dtype=float).reshape(self.obs_dim)
        h = JACOBIAN_STEP * np.eye(self.obs_dim)
        return ((self.batch(o + h) - self.batch(o - h)) / (2 * JACOBIAN_STEP)).T

    def describe(self) -> dict[str, Any]:
        return {
            "format": self.format,
            "file": str(self.path),
            "env_id": self.env_id,
            "obs_normalization": None if self.norm is None else vars(self.norm),
        }
