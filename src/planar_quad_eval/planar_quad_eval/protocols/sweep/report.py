"""The sweep's report: a Markdown table per scenario and noise kind, and a Pareto figure per
scenario (covariance and smoothness against tracking cost). No rclpy."""

from __future__ import annotations

from pathlib import Path
from typing import Any

FAMILY_COLORS = {
    "white": "black",
    "smoother": "tab:blue",
    "butterworth": "tab:orange",
    "critical": "tab:green",
}


def _m(p: dict[str, Any], key: str) -> str:
    d = p["metrics"][key]
    return f"{d['mean']:.4g} ± {d['std']:.2g}"


def _row(p: dict[str, Any], front: dict[str, list[str]]) -> str:
    """One sweep point's table row: measured (prediction), phase, Pareto membership."""
    pred = p["prediction"] or {}
    noise = p["measured_trace_sigma_x_noise_part"]
    ph = p["phase"]
    fronts = (("cov", front["covariance_vs_tracking"]), ("smooth", front["smoothness_vs_tracking"]))
    marks = [m for m, names in fronts if p["name"] in names]
    cells = [
        p["name"],
        f"{p['bandwidth_hz']:.3g}" if p.get("bandwidth_hz") else "-",
        _m(p, "action_var"),
        f"{_m(p, 'perturbation_var')} ({pred.get('perturbation_var', float('nan')):.4g})",
        _m(p, "trace_sigma_x"),
        f"{'-' if noise is None else f'{noise:.4g}'} "
        f"({pred.get('trace_sigma_x_noise_part', float('nan')):.4g})",
        *(_m(p, k) for k in ("peak_state_norm", "tracking_cost", "control_rms", "du_rms", "d2u_rms")),
        _m(p, "caps_smoothness"),
        f"{ph['phase_deg_at_1hz']:.1f}°, {1000 * ph['dc_group_delay_s']:.0f} ms",
        ", ".join(marks) or "-",
    ]
    return "| " + " | ".join(cells) + " |"


def markdown(rep: dict[str, Any]) -> str:
    plan = rep["plan"]
    lines = [
        f"# Filter sweep ({'quick' if rep['quick'] else 'full'})",
        "",
        f"{len(plan['scenarios'])} scenarios x noise {plan['noise_kinds']} (std {plan['noise_std']}, "
        f"OU correlation 0.9) x seeds {plan['seeds']} x {plan['rollouts']} rollouts x T = {plan['horizon']}, "
        f"{plan['mode']} mode, {len(rep['runs'])} graph runs in {rep['graph_wall_s']} s. Each value: the "
        "mean over rollouts per seed, then mean ± std over seeds. CAPS: `Sm = 2/(n f_s) sum_i M_i f_i` "
        "(analyzer_node.metrics.caps_smoothness). Prediction: stationary dlyap of the linearised loop with "
        "the linear stages (and the OU shaping filter); measured noise part: tr Sigma_x minus the noise-0 "
        "run's. The measured variances are per-rollout time variances over T steps from the Eq.'s raw "
        "start, so for correlated noise and strong smoothing they sit away from the stationary "
        "prediction. Phase at 1 Hz and DC group delay of the filter.",
        "",
    ]
    for key, front in rep["pareto"].items():
        sc, nk = key.split("/")
        pts = [p for p in rep["points"] if p["scenario"] == sc and p["noise_kind"] == nk]
        lines += [
            f"## {sc}, {nk} noise",
            "",
            "| condition | bandwidth Hz | action var | perturbation var (pred.) | tr Sigma_x "
            "| noise part (pred.) | J_peak | tracking cost | control RMS | du RMS | d2u RMS | CAPS "
            "| phase @1 Hz, delay | Pareto |",
            "|" + "---|" * 14,
        ]
        for p in pts:
            lines.append(_row(p, front))
        lines.append("")
    lines += ["Figures: " + ", ".join(f"`{f}`" for f in rep.get("figures", [])), ""]
    return "\n".join(lines)


def pareto_figures(rep: dict[str, Any], out: Path) -> list[str]:
    """sweep_pareto_<scenario>.png: per noise kind, tr Sigma_x and CAPS against tracking cost."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    plan = rep["plan"]
    for sc in plan["scenarios"]:
        fig, axes = plt.subplots(
            2, len(plan["noise_kinds"]), figsize=(5.5 * len(plan["noise_kinds"]), 8), squeeze=False
        )
        for col, nk in enumerate(plan["noise_kinds"]):
            pts = [p for p in rep["points"] if p["scenario"] == sc and p["noise_kind"] == nk]
            front = rep["pareto"][f"{sc}/{nk}"]
            for row, (y, fkey) in enumerate(
                (("trace_sigma_x", "covariance_vs_tracking"), ("caps_smoothness", "smoothness_vs_tracking"))
            ):
                ax = axes[row, col]
                for p in pts:
                    x_, y_ = p["metrics"]["tracking_cost"]["mean"], p["metrics"][y]["mean"]
                    on = p["name"] in front[fkey]
                    ax.scatter(
                        x_, y_, color=FAMILY_COLORS.get(p["family"], "gray"), marker="o" if on else "x", s=30
                    )
                    ax.annotate(p["name"].replace("smoother_", ""), (x_, y_), fontsize=6)
                best = sorted(
                    (p for p in pts if p["name"] in front[fkey]),
                    key=lambda p: p["metrics"]["tracking_cost"]["mean"],
                )
                ax.plot(
                    [p["metrics"]["tracking_cost"]["mean"] for p in best],
                    [p["metrics"][y]["mean"] for p in best],
                    "k:",
                    lw=1,
                )
                ax.set_xlabel("tracking cost (mean x'Qx + u'u per step)")
                ax.set_ylabel(y)
                ax.set_title(f"{sc}, {nk} noise: {y} (o = Pareto-optimal)", fontsize=8)
        fig.tight_layout()
        name = f"sweep_pareto_{sc}.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)
    return names


def suite_markdown(report: dict[str, Any]) -> list[str]:
    """run_suite's sweep part: a pointer to the sweep's own tables."""
    if "sweep" not in report:
        return []
    sw = report["sweep"]
    return [
        "## Filter sweep",
        "",
        f"{len(sw['points'])} points in {sw['graph_wall_s']} s of graph runs; every table, the "
        "predictions, the phase lags and the Pareto sets: `sweep/sweep.md` and `sweep/sweep.json`.",
        "",
    ]
