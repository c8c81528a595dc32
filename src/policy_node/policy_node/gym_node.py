"""The policy node's parameters for a Gymnasium plant, as a :class:`policy_node.gym_policy.GymPolicy`
(no rclpy): the env's sizes from ``env_id``, the file and its format, the observation statistics
from ``obs_norm_file`` or ``obs_mean``/``obs_var``."""

from __future__ import annotations

from typing import Any

from policy_node.gym_policy import GymPolicy, ObsNormalization, read_vecnormalize

#: The node's defaults of the parameters read here (a caller outside the node may omit them).
DEFAULTS: dict[str, Any] = {
    "policy": "lqr",
    "policy_file": "",
    "policy_file_trusted": False,
    "env_kwargs": "",
    "obs_norm_file": "",
    "obs_mean": None,
    "obs_var": None,
    "obs_clip": 10.0,
    "obs_epsilon": 1e-8,
    "observe_command": False,
}


def gym_policy_from_params(params: dict[str, Any]) -> GymPolicy:
    """The policy the node's parameters ask for (missing ones take the node's defaults; the
    reference runner passes a run's policy parameters); ValueError naming the value that does
    not fit."""
    from gym_sim.envs import describe, make_plant_env, parse_env_kwargs

    p = {**DEFAULTS, **params}
    if isinstance(p["env_kwargs"], dict):
        import json

        p["env_kwargs"] = json.dumps(p["env_kwargs"])

    if p["policy"] == "lqr":
        raise ValueError(
            f"env_id={p['env_id']!r} needs a policy file: set policy:=torchscript, onnx or sb3 and "
            "policy_file (lqr is the quadrotor's)"
        )
    if not p["policy_file"]:
        raise ValueError(
            f"env_id={p['env_id']!r}: policy_file is empty; expected the {p['policy']} file to run"
        )
    env = make_plant_env(p["env_id"], parse_env_kwargs(p["env_kwargs"]))
    spec = describe(env, p["env_id"])
    env.close()
    mean, var = list(p.get("obs_mean") or []), list(p.get("obs_var") or [])
    if p["obs_norm_file"] and (mean or var):
        raise ValueError("obs_norm_file and obs_mean/obs_var both set; expected one source of the statistics")
    norm = None
    if p["obs_norm_file"]:
        norm = read_vecnormalize(p["obs_norm_file"])
    elif mean or var:
        norm = ObsNormalization(tuple(mean), tuple(var), float(p["obs_clip"]), float(p["obs_epsilon"]))
    return GymPolicy(
        p["policy_file"],
        p["policy"],
        spec.obs_dim + (spec.act_dim if p["observe_command"] else 0),
        spec.act_dim,
        norm,
        bool(p["policy_file_trusted"]),
        p["env_id"],
    )
