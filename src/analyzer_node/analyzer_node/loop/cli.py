"""``structure``: per-scenario linearised closed-loop structure of a raw controller.

    ros2 run analyzer_node structure [--policy lqr|torchscript] [--policy-file F] [--json OUT]

Prints rho(A_cl), G_peak (with the power where it peaks and where growth is excluded),
kappa(V) and the Kreiss constant with the Kreiss matrix theorem bounds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from analyzer_node.loop.structure import eigvec_condition, kreiss_constant, peak_gain
from policy_node.linearise import closed_loop
from policy_node.policies import POLICY_KINDS, load_policy, policy_label
from quad_sim.scenarios import SCENARIOS


def scenario_structure(kind: str, policy_file: str | None = None) -> dict:
    """``{scenario: {rho, g_peak, k_peak, certified_at, kappa_v, kreiss, kreiss_upper, a_cl}}``."""
    rows = {}
    for key, scenario in SCENARIOS.items():
        policy = load_policy(kind, scenario, policy_file)
        loop = closed_loop(scenario, policy)
        g = peak_gain(loop.a_cl)
        k = kreiss_constant(loop.a_cl)
        rows[key] = {
            "policy": policy_label(policy),
            "rho": loop.rho,
            "g_peak": g.value,
            "k_peak": g.k_peak,
            "certified_at": g.certified_at,
            "kappa_v": eigvec_condition(loop.a_cl),
            "kreiss": k.constant,
            "kreiss_upper": k.upper,
            "a_cl": loop.a_cl.tolist(),
        }
    return rows


def markdown(rows: dict) -> str:
    lines = [
        "| scenario | policy | rho(A_cl) | G_peak (k) | kappa(V) | Kreiss K | K <= G_peak <= e n K |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, r in rows.items():
        lines.append(
            f"| {key} | {r['policy']} | {r['rho']:.4f} | {r['g_peak']:.3f} ({r['k_peak']}) | "
            f"{r['kappa_v']:.1f} | {r['kreiss']:.3f} | {r['kreiss']:.2f} <= {r['g_peak']:.2f} <= "
            f"{r['kreiss_upper']:.1f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="structure", description=__doc__.splitlines()[0])
    ap.add_argument("--policy", choices=POLICY_KINDS, nargs="+", default=list(POLICY_KINDS))
    ap.add_argument("--policy-file", default=None)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    out = {}
    try:
        for kind in args.policy:
            out[kind] = scenario_structure(kind, args.policy_file)
            print(markdown(out[kind]))
    except ValueError as exc:
        print(f"structure: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
