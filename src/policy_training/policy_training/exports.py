"""A trained SB3 policy's files: the actor's deterministic action as TorchScript (and ONNX), and
the learning curve (CSV and figure) from the training monitor's files; shared by the quadrotor's
trainer (:mod:`policy_training.train`) and a Gymnasium task's (:mod:`policy_training.train_task`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn


class Actor(nn.Module):
    """The deterministic part of an SB3 ActorCriticPolicy: state -> mean action."""

    def __init__(self, policy_net: nn.Module, action_net: nn.Module) -> None:
        super().__init__()
        self.policy_net = policy_net
        self.action_net = action_net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.action_net(self.policy_net(x))


def export_actor(model, path: Path) -> None:
    """TorchScript file of the actor's deterministic action (float32 weights): PPO's mean,
    SAC's ``tanh`` of its mean."""
    import copy

    from stable_baselines3 import SAC

    if isinstance(model, SAC):
        from policy_training.trainers import SACActor

        sac = SACActor(copy.deepcopy(model.actor.latent_pi), copy.deepcopy(model.actor.mu)).float().eval()
        torch.jit.script(sac).save(str(path))
        return
    actor = (
        Actor(copy.deepcopy(model.policy.mlp_extractor.policy_net), copy.deepcopy(model.policy.action_net))
        .float()
        .eval()
    )
    torch.jit.script(actor).save(str(path))


def export_onnx(torchscript: Path, path: Path) -> None:
    """An ONNX model of a TorchScript actor, in float64 (batch dimension free): what onnxruntime
    runs for ``policy:=onnx`` (needs the ``onnx`` package of the development extra)."""
    module = torch.jit.load(str(torchscript), map_location="cpu").double().eval()
    torch.onnx.export(
        module,
        (torch.zeros(1, 6, dtype=torch.float64),),
        str(path),
        dynamo=False,
        input_names=["state"],
        output_names=["action"],
        dynamic_axes={"state": {0: "n"}, "action": {0: "n"}},
    )


def _learning_curve(
    log_dir: Path,
    png: Path,
    csv: Path,
    title: str = "nominal hover",
    method: str = "ppo",
    ylabel: str = "return (max 200)",
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = []
    for f in sorted(log_dir.glob("*.monitor.csv")):
        for line in f.read_text().splitlines()[2:]:
            r, length, t = line.split(",")[:3]
            rows.append((float(t), float(r), int(length)))
    rows.sort()
    data = np.array(rows, dtype=float).reshape(-1, 3)  # a very short training may end none
    steps = np.cumsum(data[:, 2])
    np.savetxt(
        csv,
        np.column_stack([steps, data[:, 1], data[:, 2]]),
        delimiter=",",
        header="timesteps,episode_return,episode_length",
        comments="",
    )
    k = max(1, len(data) // 50)
    smooth = np.convolve(data[:, 1], np.ones(k) / k, mode="valid") if len(data) else data[:, 1]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(steps, data[:, 1], ".", ms=2, alpha=0.3, label="episode return")
    ax.plot(steps[k - 1 :], smooth, lw=2, label=f"moving mean ({k} episodes)")
    ax.set_xlabel("environment steps")
    ax.set_ylabel(ylabel)
    ax.set_title(f"{'PPO' if method == 'ppo' else method} on {title}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def smoothing_terms(model: object, csv_path: Path | None = None) -> dict | None:
    """The config.json summary of a regulariser's logged terms (a SmoothPPO's ``term_log``: the
    weighted terms, |PPO's policy-gradient loss| and the term's share of the actor's gradient, per
    update), or None; with ``csv_path`` every update's row is written there too."""
    log = getattr(model, "term_log", None)
    if not log:
        return None
    keys = list(dict.fromkeys(k for e in log for k in e))
    if csv_path is not None:
        import csv

        with open(csv_path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["update", *keys])
            for i, e in enumerate(log):
                w.writerow([i, *(repr(float(e.get(k, float("nan")))) for k in keys)])
    with np.errstate(all="ignore"):
        means = {k: float(np.nanmean([e.get(k, np.nan) for e in log])) for k in keys}
        medians = {
            k: float(np.nanmedian([e[k] for e in log if k in e])) for k in keys if k.startswith("grad_")
        }
    return {
        "updates": len(log),
        "mean_over_training": means,
        "median_over_training": medians,
        "last_update": log[-1],
        "scale": "weighted terms beside |PPO policy-gradient loss| (advantage-normalised), per update; "
        "grad_ratio = |term's gradient| / |PPO loss's gradient| on the actor's parameters, per minibatch "
        "before clipping (median, mean over an update's minibatches), grad_cos their cosine",
    }
