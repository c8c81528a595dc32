"""``gym_eval``'s report: report.md (a table per noise setting: return, Sm and |du| with their CIs
and the paired change against the unfiltered condition; the linearised loop per condition) and
the Pareto figure of return against smoothness. No rclpy."""

from __future__ import annotations

from pathlib import Path
from typing import Any

#: The columns of the report's tables: (metric, header, format).
COLUMNS = (
    ("return", "return", "{:.2f}"),
    ("smoothness", "Sm (ASAP)", "{:.4f}"),
    ("smoothness_caps", "Sm (CAPS)", "{:.5f}"),
    ("mean_abs_du", "mean abs du", "{:.4f}"),
    ("clipped_fraction", "clipped", "{:.3f}"),
)


def _cell(stat: dict[str, Any], fmt: str) -> str:
    lo, hi = stat["ci"]
    return f"{fmt.format(stat['mean'])} [{fmt.format(lo)}, {fmt.format(hi)}]"


def _delta(entry: dict[str, Any], metric: str) -> str:
    d = entry.get(f"delta_{metric}_pct")
    if d is None:
        return "-"
    return f"{d['mean']:+.1f} % [{d['ci'][0]:+.1f}, {d['ci'][1]:+.1f}]"


def markdown(rep: dict[str, Any]) -> str:
    plan = rep["plan"]
    lines = [
        f"# gym_eval: {plan['env_id']}",
        "",
        f"Policy `{plan['policy_file']}` ({plan['policy_format']}); {len(plan['seeds'])} seeds x "
        f"{plan['episodes']} episodes per run (common random numbers across conditions), horizon "
        f"{plan['horizon'] or 'of the env'}; {len(rep['runs'])} graph runs in {rep['graph_wall_s']} s; "
        f"every run equal to the in-process reference: {rep['all_equal_to_reference']}.",
        "",
        "Metrics on the command the plant applies (clipped to the action space); means with 95 % "
        "bootstrap CIs over the episodes; changes paired by episode against `none` under the same "
        f"noise. Action noise: white, std {rep['action_noise_std']:.4g} (env units); sensor noise: std "
        f"{plan['sensor_noise']:g} on every observation value.",
    ]
    for noise, conds in rep["table"].items():
        lines += ["", f"## noise: {noise}", ""]
        head = ["condition", *(h for _, h, _ in COLUMNS), "return vs none", "Sm vs none"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for cond, entry in conds.items():
            cells = [_cell(entry[m], f) for m, _, f in COLUMNS]
            lines.append(
                "| " + " | ".join([cond, *cells, _delta(entry, "return"), _delta(entry, "smoothness")]) + " |"
            )
    lin = rep["linear"]
    lines += ["", "## Linearised loop (plant, policy, filter)", ""]
    if lin.get("point") is None:
        lines.append(f"Not linearised: {lin.get('note', '')}")
    else:
        lines += [
            f"At the state the policy holds at step {lin['point']['step']} of rollout (seed "
            f"{plan['seeds'][0]}, episode 0) without noise or filter; the env's step differentiated by "
            "central differences, composed with the policy's Jacobian and each filter in command mode.",
            "",
            "| condition | rho | G_peak | note |",
            "|---|---|---|---|",
        ]
        for cond, e in lin["conditions"].items():
            rho = "-" if e["rho"] is None else f"{e['rho']:.4f}"
            gp = "-" if e["g_peak"] is None else f"{e['g_peak']:.3f}"
            lines.append(f"| {cond} | {rho} | {gp} | {e['note']} |")
    if rep.get("figures"):
        lines += ["", *(f"![{f}]({f})" for f in rep["figures"])]
    return "\n".join(lines) + "\n"


def pareto_figure(rep: dict[str, Any], out: Path) -> list[str]:
    """gym_pareto.png: return against Sm per condition, one panel per noise setting."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = rep["table"]
    fig, axes = plt.subplots(1, len(table), figsize=(4.5 * len(table), 3.8), squeeze=False)
    for ax, (noise, conds) in zip(axes[0], table.items(), strict=True):
        for cond, e in conds.items():
            sm, ret = e["smoothness"], e["return"]
            ax.errorbar(
                sm["mean"],
                ret["mean"],
                xerr=[[sm["mean"] - sm["ci"][0]], [sm["ci"][1] - sm["mean"]]],
                yerr=[[ret["mean"] - ret["ci"][0]], [ret["ci"][1] - ret["mean"]]],
                fmt="o",
                capsize=3,
                label=cond,
            )
        ax.set_title(f"{rep['plan']['env_id']}, noise: {noise}")
        ax.set_xlabel("Sm (ASAP), lower is smoother")
        ax.set_ylabel("episode return")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    name = "gym_pareto.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return [name]
