"""gym_sim node: any Gymnasium env (Box spaces) on the graph's generic plant node.

    ros2 run gym_sim sim --ros-args -p env_id:=Hopper-v5 [-p env_kwargs:='{"...": ...}']

The same handshake, clock, episode records and timing modes as quad_sim (lockstep, realtime at
the env's own control period, fleet of N rollouts per message;
:mod:`planar_quad_common.plant_node`), on Observation/ActionCommand (``gym/obs``, ``gym/cmd``)
and FleetObservation/FleetCommand (``gym/fleet/obs``, ``gym/fleet/cmd``); episode records on
``gym/episode``. Each episode's ``env.reset`` seed and its sensor noise derive from
(seed, episode); an episode ends at the env's termination or truncation, at ``horizon``, or
aborted (refused command, non-finite observation or reward), its reason in EpisodeInfo.
"""

from __future__ import annotations

from rclpy.parameter import Parameter

from gym_sim.core import GymPlantConfig
from gym_sim.envs import parse_env_kwargs
from gym_sim.plant import GymPlant
from planar_quad_common.node import run_node
from planar_quad_common.params import ParamSpec, declare_params, float_list_check, int_in, number_in
from planar_quad_common.plant_fleet import make_driver
from planar_quad_common.plant_node import PLANT_PARAMS, PlantNode
from planar_quad_common.protocol import U32_MAX

PARAMS = [
    ParamSpec(
        "env_id",
        "Pendulum-v1",
        "Gymnasium env id (Box observation and action spaces), e.g. Hopper-v5, LunarLander-v3.",
        lambda v: None if isinstance(v, str) and v else "expected a registered Gymnasium env id",
        True,
    ),
    ParamSpec(
        "env_kwargs",
        "",
        "gymnasium.make keyword arguments as a JSON object (e.g. '{\"continuous\": true}'); '' for none.",
        lambda v: _kwargs_refusal(v),
        True,
    ),
    ParamSpec(
        "horizon",
        0,
        "Commands per episode at most (uint32); 0: the env's own time limit (Hopper-v5 1000).",
        int_in(0, U32_MAX),
        True,
    ),
    ParamSpec(
        "obs_noise_std",
        Parameter.Type.DOUBLE_ARRAY,
        "Sensor noise: standard deviation of the Gaussian noise on each published observation "
        "component, one value for all or one per dimension (unset or [0.0]: none); seeded per "
        "(seed, episode), recorded in Observation.sensor_noise.",
        float_list_check,
        True,
    ),
    ParamSpec(
        "observe_command",
        False,
        "Append the command applied at the previous step (clipped to the action space; zeros at an "
        "episode start) to every published observation: the input of a filter-aware policy.",
        None,
        True,
    ),
    ParamSpec(
        "state_limit",
        0.0,
        "Abort the episode when any |observation component| exceeds this, in [0, 1e9] (0 disables).",
        number_in(0.0, 1e9),
    ),
    *PLANT_PARAMS,
]


def _kwargs_refusal(text: object) -> str | None:
    if not isinstance(text, str):
        return "expected a JSON object as a string"
    try:
        parse_env_kwargs(text)
    except ValueError as exc:
        return str(exc)
    return None


class GymSimNode(PlantNode):
    """Gymnasium-env simulator node (see module docstring)."""

    def __init__(self) -> None:
        super().__init__("gym_sim")
        self.p = declare_params(self, PARAMS, self._on_change)
        config = GymPlantConfig(
            self.p["env_id"],
            parse_env_kwargs(self.p["env_kwargs"]),
            self.p["horizon"],
            list(self.p["obs_noise_std"] or [0.0]),
            self.p["state_limit"],
            bool(self.p["observe_command"]),
        )
        self.p["horizon"] = config.horizon  # the env's own limit when 0: stamps and records use it
        self.plant = GymPlant(config)
        self.driver = make_driver(self)
        self.start_plant()
        spec = config.spec
        self.get_logger().info(
            f"env={spec.env_id} obs {spec.obs_dim} act {spec.act_dim} seed={self.p['seed']} "
            f"episodes={self.p['n_episodes']} horizon={config.horizon} mode={self.p['timing_mode']} "
            f"dt={spec.dt}"
        )

    def _on_change(self, values: dict) -> None:
        values = {k: v for k, v in values.items() if k != "horizon"}
        self.p.update(values)
        if "state_limit" in values:
            self.driver.set_state_limit(float(values["state_limit"]))


def main(args: list[str] | None = None) -> int:
    return run_node(GymSimNode, args, prog="gym_sim")


if __name__ == "__main__":
    raise SystemExit(main())
