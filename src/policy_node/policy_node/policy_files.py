"""Policy files users have, behind one loader, no rclpy: TorchScript (``.pt``), ONNX (``.onnx``,
run by onnxruntime: an ONNX policy process never imports torch) and stable-baselines3 (``.zip``,
the deterministic action of any SB3 algorithm's policy), each behind an observation/action spec
(:class:`PolicyIO`: which state fields in which order, scaling, clipping), checked at load with
an error that names the file and what was expected.

A network maps observations ``(N, k)`` to actions ``(N, m)``; the policy is
``u = clip(act_scale * net(obs_scale * (x[obs_fields] - obs_offset)) + act_offset, act_low, act_high)``.
"""

from __future__ import annotations

import dataclasses
import functools
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from policy_node.errors import finite_at_zero
from quad_sim.model import ACTION_DIM, STATE_DIM

#: The formats a policy file can have (the policy node's ``policy`` values besides lqr).
POLICY_FORMATS = ("torchscript", "onnx", "sb3")
#: The state fields a policy can observe, in the order of PlanarQuadState.x.
STATE_FIELDS = ("x", "z", "theta", "vx", "vz", "omega")
#: Step of the central differences of a Jacobian of a network without autograd (ONNX).
JACOBIAN_STEP = 1e-6


class PolicyFileError(ValueError):
    """A policy file cannot be used; the message names the file and what was expected."""


def _floats(name: str, v: Any, n: int | None) -> np.ndarray | None:
    """An empty spec value as None, else ``n`` finite floats (n None: any number)."""
    a = np.asarray(list(v), dtype=float)
    if a.size == 0:
        return None
    if (n is not None and a.shape != (n,)) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}={list(v)!r}: expected {n} finite numbers (or none)")
    return a


@dataclass(frozen=True)
class PolicyIO:
    """How states become observations and network outputs become commands (empty: identity)."""

    obs_fields: tuple[str, ...] = STATE_FIELDS
    obs_offset: tuple[float, ...] = ()
    obs_scale: tuple[float, ...] = ()
    act_scale: tuple[float, ...] = ()
    act_offset: tuple[float, ...] = ()
    act_low: tuple[float, ...] = ()
    act_high: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        unknown = [f for f in self.obs_fields if f not in STATE_FIELDS]
        if unknown or not self.obs_fields or len(set(self.obs_fields)) != len(self.obs_fields):
            raise ValueError(
                f"obs_fields={list(self.obs_fields)!r}: expected distinct names among "
                f"{', '.join(STATE_FIELDS)}"
            )
        k = len(self.obs_fields)
        _floats("obs_offset", self.obs_offset, k)
        scale = _floats("obs_scale", self.obs_scale, k)
        _floats("act_scale", self.act_scale, ACTION_DIM)
        _floats("act_offset", self.act_offset, ACTION_DIM)
        lo, hi = _floats("act_low", self.act_low, ACTION_DIM), _floats("act_high", self.act_high, ACTION_DIM)
        if scale is not None and np.any(scale == 0):
            raise ValueError(f"obs_scale={list(self.obs_scale)!r}: expected no zero (a field would be lost)")
        if (lo is None) != (hi is None) or (lo is not None and hi is not None and np.any(lo > hi)):
            raise ValueError(
                f"act_low={list(self.act_low)!r}, act_high={list(self.act_high)!r}: expected both or "
                f"neither, {ACTION_DIM} values each, low <= high"
            )

    @property
    def identity(self) -> bool:
        return self.obs_fields == STATE_FIELDS and not any(
            (self.obs_offset, self.obs_scale, self.act_scale, self.act_offset, self.act_low)
        )

    @functools.cached_property
    def _arrays(self) -> dict[str, Any]:
        """The field index and the spec as arrays, made once (the policy runs every step)."""
        arrays: dict[str, Any] = {"index": [STATE_FIELDS.index(f) for f in self.obs_fields]}
        for name in ("obs_offset", "obs_scale", "act_scale", "act_offset", "act_low", "act_high"):
            arrays[name] = np.asarray(getattr(self, name)) if getattr(self, name) else None
        return arrays

    def observe(self, xs: np.ndarray) -> np.ndarray:
        """Observations ``(N, k)`` of states ``(N, 6)``."""
        s = self._arrays
        obs = np.asarray(xs, dtype=float)[:, s["index"]]
        if s["obs_offset"] is not None:
            obs = obs - s["obs_offset"]
        if s["obs_scale"] is not None:
            obs = obs * s["obs_scale"]
        return obs

    def command(self, a: np.ndarray) -> np.ndarray:
        """Commands ``(N, 2)`` of network outputs ``(N, 2)``."""
        s = self._arrays
        u = np.asarray(a, dtype=float)
        if s["act_scale"] is not None:
            u = u * s["act_scale"]
        if s["act_offset"] is not None:
            u = u + s["act_offset"]
        if s["act_low"] is not None:
            u = np.clip(u, s["act_low"], s["act_high"])
        return u


def detect_format(path: Path) -> str | None:
    """The format a file's bytes say it has (None: none of ours): a zip holding ``data`` and
    ``policy.pth`` is an SB3 save, another zip with ``code/`` a TorchScript archive; an ONNX model
    is a protobuf whose first field is its IR version (byte 0x08)."""
    with path.open("rb") as fh:
        head = fh.read(4)
    if head[:2] == b"PK":
        try:
            names = zipfile.ZipFile(path).namelist()
        except zipfile.BadZipFile:
            return None
        if "data" in names and "policy.pth" in names:
            return "sb3"
        if any("/code/" in n or n.startswith("code/") for n in names):
            return "torchscript"
        return None
    return "onnx" if head[:1] == b"\x08" else None


_WHAT = {
    "torchscript": "a TorchScript actor (.pt, torch.jit.save)",
    "onnx": "an ONNX model (.onnx, torch.onnx.export)",
    "sb3": "a stable-baselines3 save (.zip, model.save)",
}


def check_format(path: Path, fmt: str) -> None:
    """PolicyFileError naming the file unless it exists and holds a ``fmt`` policy."""
    where = f"policy_file {str(path)!r}"
    if path.is_dir():
        raise PolicyFileError(f"{where} is a directory; expected {_WHAT[fmt]}")
    if not path.is_file():
        raise PolicyFileError(f"{where} does not exist; expected {_WHAT[fmt]}")
    found = detect_format(path)
    if found in ("sb3", "torchscript"):  # both inflate the zip: its declared sizes bounded first
        from policy_node.sb3_file import SB3FileError, check_inflated_size

        try:
            check_inflated_size(path).close()
        except SB3FileError as exc:
            raise PolicyFileError(f"{where} {exc}") from None
    if found != fmt:
        said = f"is {_WHAT[found]}" if found else "is none of " + ", ".join(_WHAT.values())
        hint = f" (set policy:={found})" if found else ""
        raise PolicyFileError(f"{where} {said}; expected {_WHAT[fmt]}{hint}")


class _Onnx:
    """An ONNX model on onnxruntime, one thread (the node and the reference compute the same bits)."""

    def __init__(self, path: Path) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        inp = self.session.get_inputs()
        if len(inp) != 1:
            raise PolicyFileError(f"has {len(inp)} inputs; expected one (the observation batch)")
        self.input = inp[0].name
        self.dtype = np.float32 if inp[0].type == "tensor(float)" else np.float64
        last = inp[0].shape[-1] if inp[0].shape else None
        self.input_size: int | None = last if isinstance(last, int) else None
        first = inp[0].shape[0] if len(inp[0].shape or ()) > 1 else None
        #: A batch dimension fixed in the model (None: free), which no fleet larger than it fits.
        self.batch_size: int | None = first if isinstance(first, int) else None
        if self.batch_size is not None and self.batch_size != 1:
            raise PolicyFileError(
                f"has a fixed batch dimension of {self.batch_size} (input {self.input!r} of shape "
                f"{list(inp[0].shape)}); expected a free one (dynamic_axes) or 1"
            )

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self.session.run(None, {self.input: obs.astype(self.dtype)})[0], dtype=float)


class _Torch:
    """A TorchScript actor in float64 on one thread."""

    input_size: int | None = None
    batch_size: int | None = None

    def __init__(self, path: Path) -> None:
        import torch

        torch.set_num_threads(1)
        self.torch = torch
        self.module = torch.jit.load(str(path), map_location="cpu").double().eval()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with self.torch.no_grad():
            return self.module(self.torch.as_tensor(obs, dtype=self.torch.float64)).numpy()


class _SB3:
    """The policy of a stable-baselines3 save, whatever the algorithm: its deterministic action
    (the mean of a Gaussian, a squashed one unscaled to the action space), without SB3's clip to
    the action space (the spec's ``act_low``/``act_high`` clip instead), in the saved float32.
    Read without running the file's code unless ``trusted`` (:mod:`policy_node.sb3_file`)."""

    def __init__(self, path: Path, trusted: bool = False) -> None:
        import torch

        from policy_node.sb3_file import SB3FileError, read_sb3

        torch.set_num_threads(1)
        self.torch = torch
        try:
            data, state = read_sb3(path, trusted)
        except SB3FileError as exc:
            hint = (
                ""
                if trusted
                else " (policy_file_trusted:=true loads it with SB3's own loader, running its code)"
            )
            raise PolicyFileError(f"{exc}{hint}") from None
        missing = [k for k in ("policy_class", "observation_space", "action_space") if k not in data]
        if missing:
            raise PolicyFileError(f"holds no {', '.join(missing)} (an SB3 save of an algorithm)")
        policy = data["policy_class"](
            observation_space=data["observation_space"],
            action_space=data["action_space"],
            lr_schedule=lambda _: 0.0,
            **(data.get("policy_kwargs") or {}),
        )
        policy.load_state_dict(state)
        self.policy = policy.eval()
        shape = getattr(data["observation_space"], "shape", None)
        self.input_size: int | None = int(shape[-1]) if shape else None
        self.batch_size: int | None = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with self.torch.no_grad():
            a = self.policy._predict(self.torch.as_tensor(obs, dtype=self.torch.float32), deterministic=True)
        a = a.numpy().astype(float)
        return self.policy.unscale_action(a) if self.policy.squash_output else a


class _Net(Protocol):
    """A network of one of the formats: observations ``(N, k)`` to outputs ``(N, m)``."""

    input_size: int | None
    batch_size: int | None

    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


_NETS: dict[str, type[_Onnx] | type[_Torch] | type[_SB3]] = {
    "onnx": _Onnx,
    "torchscript": _Torch,
    "sb3": _SB3,
}


def load_net(path: Path, fmt: str, trusted: bool = False) -> _Net:
    """The network of a policy file of format ``fmt``; PolicyFileError naming the file."""
    where = f"policy_file {str(path)!r}"
    if fmt not in _NETS:
        raise PolicyFileError(f"{where}: format {fmt!r} unknown; expected one of {', '.join(POLICY_FORMATS)}")
    check_format(path, fmt)
    try:
        return _SB3(path, trusted) if fmt == "sb3" else _NETS[fmt](path)
    except PolicyFileError as exc:
        raise PolicyFileError(f"{where} {exc}") from None
    except Exception as exc:  # the runtimes raise their own types for bad files
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise PolicyFileError(f"{where} cannot be loaded as {_WHAT[fmt]}: {first}") from exc


class FilePolicy:
    """A policy file of one of :data:`POLICY_FORMATS` behind a :class:`PolicyIO`: ``u = policy(x)``."""

    def __init__(self, path: str | Path, fmt: str, io: PolicyIO = PolicyIO(), trusted: bool = False) -> None:
        self.path, self.format, self.io = Path(path), fmt, io
        self.net = load_net(self.path, fmt, trusted)
        self._check(f"policy_file {str(self.path)!r}")

    def _check(self, where: str) -> None:
        k = len(self.io.obs_fields)
        if self.net.input_size is not None and self.net.input_size != k:
            raise PolicyFileError(
                f"{where} takes observations of {self.net.input_size} values; the spec gives {k} "
                f"(obs_fields {list(self.io.obs_fields)})"
            )
        try:
            out = np.asarray(self.net(self.io.observe(np.zeros((1, STATE_DIM)))), dtype=np.float64)
        except Exception as exc:
            raise PolicyFileError(
                f"{where} does not accept a batch of {k}-value observations {list(self.io.obs_fields)}: "
                f"{str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__}"
            ) from exc
        if out.shape != (1, ACTION_DIM):
            raise PolicyFileError(
                f"{where} maps a (1, {k}) observation batch to {out.shape}; expected (1, {ACTION_DIM}) "
                "rotor commands"
            )
        reason = finite_at_zero(where, out)
        if reason is not None:
            raise PolicyFileError(reason)

    def batch(self, xs: np.ndarray) -> np.ndarray:
        """Commands ``(N, 2)`` for states ``(N, 6)``."""
        xs = np.asarray(xs, dtype=float).reshape(-1, STATE_DIM)
        return self.io.command(self.net(self.io.observe(xs)))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.batch(np.asarray(x, dtype=float).reshape(1, STATE_DIM))[0]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """du/dx at ``x`` by central differences of step :data:`JACOBIAN_STEP`, ``(2, 6)``."""
        x = np.asarray(x, dtype=float).reshape(STATE_DIM)
        h = JACOBIAN_STEP * np.eye(STATE_DIM)
        return ((self.batch(x + h) - self.batch(x - h)) / (2 * JACOBIAN_STEP)).T

    def describe(self) -> dict[str, Any]:
        return {"format": self.format, "file": str(self.path), "io": dataclasses.asdict(self.io)}
