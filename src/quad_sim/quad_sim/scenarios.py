"""The CI-3 scenario table: the one place the four planar-quadrotor scenarios are defined.

Each scenario has the plant the simulator integrates, the design model the raw controller
assumes (equal to the plant except in payload mismatch), the control period, and the box
from which initial conditions are drawn. The operating point of every scenario is hover
at the origin with ``u = 0`` (the plant's own hover thrust, i.e. the vehicle's thrust trim
is calibrated; what the mismatch scenario gets wrong is the controller's model).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planar_quad_common.seeding import STREAM_INITIAL_STATE, episode_rng
from quad_sim.model import ACTION_DIM, STATE_DIM, QuadParams

#: Control period [s] of every scenario (50 Hz); one command per period, RK4 over it.
DEFAULT_DT = 0.02

NOMINAL_PARAMS = QuadParams(mass=1.0, arm_length=0.2, inertia=0.01, gravity=9.81, max_thrust=9.0)


@dataclass(frozen=True)
class Scenario:
    """One row of the scenario table."""

    key: str
    abbrev: str
    title: str
    rationale: str
    plant: QuadParams
    design: QuadParams
    #: Half-widths of the uniform box of initial states around the operating point.
    init_half_width: tuple[float, ...]
    dt: float = DEFAULT_DT
    x_op: tuple[float, ...] = field(default=(0.0,) * STATE_DIM)
    u_op: tuple[float, ...] = field(default=(0.0,) * ACTION_DIM)

    @property
    def matched(self) -> bool:
        """True when the controller's design model is the plant."""
        return self.plant == self.design

    def initial_state(self, seed: int, episode: int) -> np.ndarray:
        """Seeded initial state x_0 for ``(seed, episode)``: uniform in the scenario's box."""
        rng = episode_rng(seed, episode, STREAM_INITIAL_STATE)
        half = np.asarray(self.init_half_width, dtype=float)
        return np.asarray(self.x_op, dtype=float) + rng.uniform(-half, half)


_SMALL_BOX = (0.5, 0.5, 0.2, 0.3, 0.3, 0.3)

SCENARIOS: dict[str, Scenario] = {
    s.key: s
    for s in (
        Scenario(
            key="nominal_hover",
            abbrev="NH",
            title="Nominal hover",
            rationale="Baseline operating point with matched dynamics: the design vehicle "
            "(1.0 kg, 0.2 m arm, thrust-to-weight 1.83) recovering hover at the origin.",
            plant=NOMINAL_PARAMS,
            design=NOMINAL_PARAMS,
            init_half_width=_SMALL_BOX,
        ),
        Scenario(
            key="heavy_payload",
            abbrev="HP",
            title="Heavy payload",
            rationale="Mass/inertia shift with slower translational dynamics: +50% mass "
            "and +60% inertia with 10 N rotors, so thrust-to-weight drops to 1.36 and the "
            "control authority per normalised unit shrinks (known payload: matched model).",
            plant=QuadParams(mass=1.5, arm_length=0.2, inertia=0.016, gravity=9.81, max_thrust=10.0),
            design=QuadParams(mass=1.5, arm_length=0.2, inertia=0.016, gravity=9.81, max_thrust=10.0),
            init_half_width=_SMALL_BOX,
        ),
        Scenario(
            key="agile_pitch",
            abbrev="AP",
            title="Agile pitch",
            rationale="More aggressive attitude response with stronger transient coupling: "
            "half the pitch inertia (light frame) and a wider initial pitch/pitch-rate box "
            "(0.5 rad, 1.0 rad/s), so attitude transients feed the translation strongly.",
            plant=QuadParams(mass=1.0, arm_length=0.2, inertia=0.005, gravity=9.81, max_thrust=9.0),
            design=QuadParams(mass=1.0, arm_length=0.2, inertia=0.005, gravity=9.81, max_thrust=9.0),
            init_half_width=(0.5, 0.5, 0.5, 0.3, 0.3, 1.0),
        ),
        Scenario(
            key="payload_mismatch",
            abbrev="PM",
            title="Payload mismatch",
            rationale="Model mismatch under parameter error: the vehicle carries an "
            "unmodelled payload (+35% mass, +40% inertia, 10 N rotors) while the raw "
            "controller keeps the nominal design model.",
            plant=QuadParams(mass=1.35, arm_length=0.2, inertia=0.014, gravity=9.81, max_thrust=10.0),
            design=NOMINAL_PARAMS,
            init_half_width=_SMALL_BOX,
        ),
    )
}

SCENARIO_KEYS: tuple[str, ...] = tuple(SCENARIOS)


def get_scenario(name: str) -> Scenario:
    """Scenario by key or abbreviation (case-insensitive); a clear error for an unknown name."""
    key = str(name).strip().lower()
    for s in SCENARIOS.values():
        if key in (s.key, s.abbrev.lower()):
            return s
    valid = ", ".join(f"{s.key} ({s.abbrev})" for s in SCENARIOS.values())
    raise ValueError(f"unknown scenario {name!r}; expected one of: {valid}")


def scenario_name(v: object) -> str | None:
    """Parameter check: the reason ``v`` is refused as a scenario name, or None."""
    try:
        get_scenario(str(v))
    except ValueError:
        return f"expected one of {', '.join(SCENARIO_KEYS)}"
    return None


def scenario_table_markdown() -> str:
    """The scenario table as Markdown (printed by ``ros2 run quad_sim scenarios``)."""
    rows = [
        "| key | abbrev | mass kg | inertia kg m^2 | arm m | max thrust N | T/W | controller model | "
        "init box [x, z, theta, vx, vz, omega] | why |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in SCENARIOS.values():
        p = s.plant
        model = "plant" if s.matched else f"nominal ({s.design.mass} kg, {s.design.inertia} kg m^2)"
        rows.append(
            f"| {s.key} | {s.abbrev} | {p.mass} | {p.inertia} | {p.arm_length} | {p.max_thrust} | "
            f"{2 * p.max_thrust / p.weight:.2f} | {model} | {list(s.init_half_width)} | {s.rationale} |"
        )
    return "\n".join(rows)


def main() -> int:
    """CLI: print the scenario table."""
    print(scenario_table_markdown())
    print(
        f"\nAll scenarios: dt = {DEFAULT_DT} s, g = {NOMINAL_PARAMS.gravity} m/s^2, "
        "operating point hover at the origin with u = 0."
    )
    return 0
