"""Trained-policy folders, complete or absent, no rclpy: a training writes into a staging folder
beside its target and the result replaces the target whole at the end (a policy.pt of one
training never sits beside the evaluation of another); a folder is complete when every file a
trained policy has is there and its config parses. :class:`TrainedPolicy` is the one place a
policy's folder, config and node parameters follow from its method, seed and root.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: What the report and the node read from every policy's config.json.
CONFIG_KEYS = ("timesteps", "wall_s")
#: The files of a trained policy (``train``) and of an evaluated one (``train_methods``).
TRAINED_FILES = ("policy.pt", "config.json", "learning_curve.csv")
EVALUATED_FILES = (*TRAINED_FILES, "eval.json")
#: The files of a policy trained on a Gymnasium task (``train --env``): SB3's zip beside the actor.
TASK_FILES = ("policy.zip", *TRAINED_FILES)


def policy_dir_name(method: str, seed: int) -> str:
    """The folder name of one trained policy: ``<method>_s<seed>``."""
    return f"{method}_s{seed}"


def trained_root() -> Path:
    """Where the shipped trained policies are: the installed share directory, else the source
    tree (what a retrain replaces and the head-to-head reads by default)."""
    from policy_node.policies import shipped_policy_path

    return shipped_policy_path().parents[1]


def field_root() -> Path:
    """Where the shipped policies of Gymnasium tasks are: ``<trained root>/field/<env_id>/``."""
    return trained_root() / "field"


@dataclass(frozen=True)
class TrainedPolicy:
    """One trained policy: its training method and seed, and the folder of such folders."""

    method: str
    seed: int
    root: Path

    @property
    def name(self) -> str:
        return policy_dir_name(self.method, self.seed)

    @property
    def folder(self) -> Path:
        return Path(self.root) / self.name

    @property
    def present(self) -> bool:
        return (self.folder / "policy.pt").is_file()

    def config(self) -> dict[str, Any]:
        """Its config.json (:func:`read_config`)."""
        return read_config(self.folder)

    def node_params(self) -> dict[str, Any]:
        """The policy node's parameters: its TorchScript file and what its config.json asks the
        node for (``obs_command_beta`` of a ``ppo_filtered`` policy); FileNotFoundError naming
        what is missing and the command that trains it."""
        absent = [f for f in ("policy.pt", "config.json") if not (self.folder / f).is_file()]
        if absent:
            what = "" if len(absent) == 2 else ": no " + absent[0]
            raise FileNotFoundError(
                f"policy {self.name} is missing ({self.folder}{what}): train it with "
                f"`ros2 run policy_training train_methods --methods {self.method} --seeds {self.seed}`"
            )
        extra = self.config().get("policy_params", {})
        return {"policy": "torchscript", "policy_file": str(self.folder / "policy.pt"), **extra}


def read_config(folder: Path) -> dict[str, Any]:
    """A trained policy's config.json (ValueError naming the file when it is no JSON object
    with :data:`CONFIG_KEYS`)."""
    path = Path(folder) / "config.json"
    try:
        config = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"config {str(path)!r} cannot be read as JSON: {exc}") from None
    if not isinstance(config, dict) or any(k not in config for k in CONFIG_KEYS):
        raise ValueError(f"config {str(path)!r}: expected a JSON object with {', '.join(CONFIG_KEYS)}")
    return config


def incomplete(folder: Path, files: tuple[str, ...] = EVALUATED_FILES) -> str | None:
    """Why ``folder`` is no complete policy folder (None: it is)."""
    folder = Path(folder)
    if not folder.is_dir():
        return f"{folder} does not exist"
    missing = [f for f in files if not (folder / f).is_file()]
    if missing:
        return f"{folder} has no {', '.join(missing)}"
    try:
        read_config(folder)
    except ValueError as exc:
        return str(exc)
    return None


def staging_path(out: Path) -> Path:
    """The staging folder of ``out``: beside it (same file system, so the rename is atomic),
    hidden, named by this process."""
    out = Path(out)
    return out.parent / f".{out.name}.partial-{os.getpid()}"


def swap_in(staged: Path, out: Path) -> None:
    """``staged`` becomes ``out``; an existing ``out`` is replaced whole (renamed away first, so
    ``out`` is always one complete folder or the other)."""
    out = Path(out)
    old = out.parent / f".{out.name}.old-{os.getpid()}"
    if out.exists():
        out.rename(old)
    Path(staged).rename(out)
    shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def staged(out: Path) -> Iterator[Path]:
    """A fresh staging folder for ``out``, swapped in when the block ends normally and removed
    when it raises (Ctrl-C included): nothing half-written is ever left at ``out``."""
    tmp = staging_path(out)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    swap_in(tmp, out)
