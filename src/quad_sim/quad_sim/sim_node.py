"""quad_sim node: the planar quadrotor's parameters on the graph's generic plant node.

Start-up (peers, handshake), episode info and the run's end are
:mod:`planar_quad_common.plant_node`'s; what happens per step is the timing mode's driver
(:mod:`planar_quad_common.plant_drivers`: lockstep, realtime or fleet), on this plant's cores
and messages (:class:`quad_sim.plant.QuadPlant`).
"""

from __future__ import annotations

from planar_quad_common.node import run_node
from planar_quad_common.params import ParamSpec, declare_params, int_in, number_in
from planar_quad_common.plant_fleet import make_driver
from planar_quad_common.plant_node import PLANT_PARAMS, PlantNode
from planar_quad_common.protocol import U32_MAX
from quad_sim.plant import QuadPlant
from quad_sim.scenarios import get_scenario, scenario_name

PARAMS = [
    ParamSpec(
        "scenario",
        "nominal_hover",
        "Scenario key or abbreviation from the scenario table.",
        scenario_name,
        True,
    ),
    ParamSpec("horizon", 80, "Commands per episode (T, uint32).", int_in(1, U32_MAX), True),
    ParamSpec(
        "state_limit",
        100.0,
        "Abort the episode when any |state component| exceeds this, in [0, 1e9] (0 disables).",
        number_in(0.0, 1e9),
    ),
    *PLANT_PARAMS,
]


class SimNode(PlantNode):
    """Planar-quadrotor simulator node (see module docstring)."""

    def __init__(self) -> None:
        super().__init__("quad_sim")
        self.p = declare_params(self, PARAMS, self._on_change)
        self.scenario = get_scenario(self.p["scenario"])
        self.plant = QuadPlant(self.scenario)
        self.driver = make_driver(self)
        self.start_plant()
        self.get_logger().info(
            f"scenario={self.scenario.key} seed={self.p['seed']} episodes={self.p['n_episodes']} "
            f"horizon={self.p['horizon']} mode={self.p['timing_mode']} dt={self.scenario.dt}"
        )

    def _on_change(self, values: dict) -> None:
        self.p.update(values)
        if "state_limit" in values:
            self.driver.set_state_limit(float(values["state_limit"]))


def main(args: list[str] | None = None) -> int:
    return run_node(SimNode, args, prog="quad_sim")


if __name__ == "__main__":
    raise SystemExit(main())
