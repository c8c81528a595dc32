"""A stable-baselines3 save read without running its code, no rclpy.

SB3's own loader unpickles the ``data`` entry's serialized values (cloudpickle), so a crafted
``.zip`` runs code when it is loaded. Here the sizes the zip's directory declares are bounded
before anything is inflated (a zip bomb is refused by them), ``data`` is read as the JSON it is,
the four values a policy needs (``policy_class``, ``observation_space``, ``action_space``,
``policy_kwargs``) are unpickled by an allowlist (SB3 and sb3-contrib policy classes, Gymnasium
spaces, torch activations and optimizers, numpy arrays and scalars: nothing else is looked up,
so nothing else can be called), and the weights are loaded weights-only. ``trusted=True``
(the policy node's ``policy_file_trusted``) uses SB3's loader instead, for a file whose custom
classes the allowlist refuses.
"""

from __future__ import annotations

import base64
import importlib
import io
import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

#: The most a policy zip may inflate to, all entries together (a 4 x 1024 MLP's policy and
#: optimizer state are about 50 MB), and its ``data`` entry (JSON text).
MAX_INFLATED = 256 * 2**20
MAX_DATA = 16 * 2**20
#: The values of ``data`` that rebuild a policy.
POLICY_KEYS = ("policy_class", "observation_space", "action_space", "policy_kwargs")
#: Globals that only rebuild values (numpy arrays, dtypes and scalars; containers).
_VALUE_GLOBALS = {
    ("numpy", "dtype"),
    ("numpy", "ndarray"),
    ("copyreg", "_reconstructor"),
    *(
        (f"{np_core}.{mod}", name)
        for np_core in ("numpy.core", "numpy._core")
        for mod, name in (
            ("multiarray", "scalar"),
            ("multiarray", "_reconstruct"),
            ("numeric", "_frombuffer"),
        )
    ),
    *(
        ("builtins", n)
        for n in ("object", "set", "frozenset", "tuple", "list", "dict", "slice", "float", "int", "bool")
    ),
    ("collections", "OrderedDict"),
    # a space's random generator (numpy.random's own pickling)
    *(
        ("numpy.random._pickle", n)
        for n in ("__generator_ctor", "__bit_generator_ctor", "__randomstate_ctor")
    ),
    ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
    ("numpy.random.bit_generator", "SeedSequence"),
    *(
        (f"numpy.random._{mod}", name)
        for mod, name in (
            ("pcg64", "PCG64"),
            ("pcg64", "PCG64DXSM"),
            ("mt19937", "MT19937"),
            ("philox", "Philox"),
            ("sfc64", "SFC64"),
        )
    ),
}
#: Modules whose classes may be named, each with the base class they must derive from.
_CLASS_FAMILIES = (
    (("stable_baselines3.", "sb3_contrib."), "stable_baselines3.common.policies", "BasePolicy"),
    (("stable_baselines3.", "sb3_contrib."), "torch.nn", "Module"),
    (("gymnasium.spaces.",), "gymnasium.spaces", "Space"),
    (("torch.nn.modules.",), "torch.nn", "Module"),
    (("torch.optim.",), "torch.optim", "Optimizer"),
)


class SB3FileError(ValueError):
    """A stable-baselines3 save that cannot be read safely; the message says why."""


class _Allowlisted(pickle.Unpickler):
    """An unpickler that looks up only :data:`_VALUE_GLOBALS` and the classes of
    :data:`_CLASS_FAMILIES`."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _VALUE_GLOBALS:
            return super().find_class(module, name)
        for prefixes, base_module, base_name in _CLASS_FAMILIES:
            if module.startswith(prefixes) and "." not in name:
                obj = getattr(importlib.import_module(module), name, None)
                base = getattr(importlib.import_module(base_module), base_name)
                if isinstance(obj, type) and issubclass(obj, base):
                    return obj
        raise SB3FileError(
            f"names {module}.{name}, which is not among the classes a policy is rebuilt from (SB3 and "
            "sb3-contrib policies, Gymnasium spaces, torch activations and optimizers, numpy values)"
        )


def check_inflated_size(path: Path, limit: int = MAX_INFLATED) -> zipfile.ZipFile:
    """The open zip, once the sizes its directory declares are within ``limit`` (a member cannot
    inflate beyond its declared size: zipfile stops there)."""
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile as exc:
        raise SB3FileError(f"is not a readable zip ({exc})") from None
    infos = zf.infolist()
    total = sum(i.file_size for i in infos)
    if total > limit:
        big = max(infos, key=lambda i: i.file_size)
        packed = sum(i.compress_size for i in infos)
        zf.close()
        raise SB3FileError(
            f"would inflate to {total / 2**20:.1f} MB ({big.filename!r} alone {big.file_size / 2**20:.1f} "
            f"MB) from {packed / 2**20:.2f} MB compressed; at most {limit / 2**20:.0f} MB is inflated "
            "(a policy's weights are far smaller: a zip bomb?), nothing was"
        )
    return zf


def _value(key: str, v: Any) -> Any:
    if isinstance(v, dict) and ":serialized:" in v:
        try:
            raw = base64.b64decode(v[":serialized:"], validate=True)
            return _Allowlisted(io.BytesIO(raw)).load()
        except SB3FileError as exc:
            raise SB3FileError(f"its {key!r} {exc}") from None
        except Exception as exc:
            raise SB3FileError(f"its {key!r} cannot be decoded: {type(exc).__name__}: {exc}") from None
    return v


def read_sb3(path: Path, trusted: bool = False) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(data, policy state dict)`` of an SB3 save: ``data`` holds :data:`POLICY_KEYS`
    (SB3's full ``data`` when ``trusted``)."""
    import torch

    with check_inflated_size(path) as zf:
        names = set(zf.namelist())
        if "data" not in names or "policy.pth" not in names:
            raise SB3FileError("holds no 'data' and 'policy.pth' (an SB3 save of an algorithm)")
        if trusted:
            from stable_baselines3.common.save_util import load_from_zip_file

            data, params, _ = load_from_zip_file(str(path), device="cpu", print_system_info=False)
            if data is None or params is None or "policy" not in params:
                raise SB3FileError("holds no policy class and weights (an SB3 save of an algorithm)")
            return data, params["policy"]
        if zf.getinfo("data").file_size > MAX_DATA:
            raise SB3FileError(f"has a 'data' entry over {MAX_DATA // 2**20} MB; expected JSON of a few KB")
        try:
            doc = json.loads(zf.read("data"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise SB3FileError(f"has a 'data' entry that is not JSON ({exc})") from None
        if not isinstance(doc, dict) or "policy_class" not in doc:
            raise SB3FileError("has a 'data' entry without a policy_class (an SB3 save of an algorithm)")
        data = {k: _value(k, doc[k]) for k in POLICY_KEYS if k in doc}
        try:
            state = torch.load(io.BytesIO(zf.read("policy.pth")), map_location="cpu", weights_only=True)
        except Exception as exc:
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise SB3FileError(
                f"has weights (policy.pth) that cannot be loaded weights-only: {first}"
            ) from None
    return data, state
