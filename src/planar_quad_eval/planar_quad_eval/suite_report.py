"""``run_suite``'s report: Markdown tables and Fig. 4, with the paper's figure beside ours."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.markdown import table_section
from planar_quad_eval import paper

#: The two CI-2 conditions: beta as the paper states it, and the beta its numbers imply.
CI2_TAGS = ("at_beta_0.85", "at_implied_beta")


def _pm(d: dict[str, Any]) -> str:
    return f"{d['mean']:.2f} ± {d['std']:.2f}"


def markdown(report: dict[str, Any]) -> str:
    """The report as Markdown: every table with the paper's figure beside ours."""
    lines = [
        f"# Evaluation suite ({'quick' if report['quick'] else 'full'})",
        "",
        f"Run {report['started']} on {report['machine']}; wall time {report['wall_s']:.1f} s.",
        "",
    ]
    if "ci1" in report:
        c1 = report["ci1"]
        p = c1["paper"]
        lines += [
            "## Table II: CI-1 and CI-2 key results (paper beside ours)",
            "",
            "Synthetic family (see `planar_quad_eval.synthetic_protocols`): Lambda = diag(0.93, 0.80, 0.60), "
            f"S(alpha) upper shear, G = e3, W = 0.2^2; {len(c1['alphas'])} alphas in [0, 10], "
            f"{c1['rollouts']} rollouts, T = 80, x_0 = 0. Eigenvalues across the sweep vary by at most "
            f"{c1['eigenvalues_spread']:.1e}, rho by {c1['rho_spread']:.1e}.",
            "",
            "| metric | paper | ours |",
            "|---|---|---|",
            f"| CI-1 corr(kappa, tr Sigma_x) | {p['corr_trace']} [{p['corr_trace_ci'][0]}, "
            f"{p['corr_trace_ci'][1]}] "
            f"| {c1['corr_trace']:.3f} [{c1['corr_trace_ci'][0]:.3f}, {c1['corr_trace_ci'][1]:.3f}] |",
            f"| CI-1 corr(kappa, G_peak) | {p['corr_gpeak']} [{p['corr_gpeak_ci'][0]}, 1.000) "
            f"| {c1['corr_gpeak']:.3f} [{c1['corr_gpeak_ci'][0]:.3f}, {c1['corr_gpeak_ci'][1]:.4f}] |",
        ]
    if "ci2" in report:
        c2, p = report["ci2"], report["ci2"]["paper"]
        for tag in CI2_TAGS:
            r = c2[tag]
            w, f = r["white"], r["filtered"]
            lines += [
                f"| CI-2 action var (beta {r['beta']:.3f}) | {p['action_var'][0]} → {p['action_var'][1]} "
                f"({paper.CI2_ACTION_VAR_REDUCTION_PCT}%) "
                f"| {w['action_var']:.4g} → {f['action_var']:.4g} ({r['action_var_reduction_pct']:.1f}%) |",
                f"| CI-2 tr Sigma_x (beta {r['beta']:.3f}) | {p['trace_sigma_x'][0]} → "
                f"{p['trace_sigma_x'][1]} "
                f"({paper.CI2_TRACE_SIGMA_X_REDUCTION_PCT}%) | {w['trace_sigma_x']:.4g} → "
                f"{f['trace_sigma_x']:.4g} "
                f"({r['trace_sigma_x_reduction_pct']:.1f}%); Lyapunov {w['lyapunov_trace_sigma_x']:.4g} → "
                f"{f['lyapunov_trace_sigma_x']:.4g} |",
                f"| CI-2 J_peak (beta {r['beta']:.3f}) | {p['j_peak'][0]} → {p['j_peak'][1]} "
                f"| {w['j_peak']:.4g} → {f['j_peak']:.4g} |",
                f"| CI-2 G_peak (beta {r['beta']:.3f}) | {p['g_peak'][0]} → {p['g_peak'][1]} "
                f"| {w['g_peak']:.4g} → {f['g_peak']:.4g} |",
            ]
        r = c2["at_implied_beta"]
        lines += [
            "",
            f"CI-2 uses A_cl(alpha = {r['alpha']}), kappa(V) = {r['kappa_v']:.3g}, rho = {r['rho']:.2f}. "
            f"The implied beta {r['beta']:.4f} is the "
            "one whose white-noise variance ratio beta/(2-beta) equals the paper's 0.00317/0.0399.",
            "",
        ]
    if "ci3" in report:
        lines += ci3_markdown(report["ci3"])
    if report.get("figures"):
        lines += ["## Figures", ""] + [f"- `{f}`" for f in report["figures"]]
    return "\n".join(lines) + "\n"


def _aggregate_md(c3: dict[str, Any]) -> list[str]:
    plan = c3["plan"]
    lines = [
        "",
        "## CI-3: planar quadrotor through the node graph",
        "",
        f"{len(plan['scenarios'])} scenarios x noise {plan['noise_levels']} x seeds {plan['seeds']} x "
        f"{plan['rollouts']} rollouts x T = {plan['horizon']}, policy `{plan['policy']}`, lockstep, "
        f"fleet mode ({len(c3['runs'])} graph runs, each its own ROS domain). Reductions are pooled over "
        "the rollouts and steps of a seed (100 (mean_white - mean_filtered) / mean_white of the "
        "per-rollout metric); Fig. 4: per seed the mean over scenarios, then mean ± std over seeds. "
        "`action var` is the applied input u_app (policy reaction included), `perturbation var` is "
        "u_app - u_pi (the injected path alone).",
    ] + table_section(
        "### Fig. 4 aggregate (paper beside ours)",
        "mode | beta | noise | action var red. % | paper | cov red. % | paper | perturbation var red. % "
        "| J_peak red. %",
    )
    for a in c3["aggregate"]:
        pap = a["paper"] or ("-", "-")
        lines.append(
            f"| {a['mode']} | {a['beta']:.3f} ({a['beta_tag']}) | {a['noise_level']:.2f} | "
            f"{_pm(a['action_var_reduction_pct'])} | {pap[0]} | {_pm(a['cov_reduction_pct'])} | {pap[1]} | "
            f"{_pm(a['perturbation_var_reduction_pct'])} | {_pm(a['j_peak_reduction_pct'])} |"
        )
    return lines


def _table4_row(t: dict[str, Any], structure: dict[str, Any]) -> str:
    p = t["paper"] or (None, "-", "", "-", "")
    gp = structure.get(t["abbrev"], {}).get("g_peak", float("nan"))
    pa = f"{p[1]} ± {p[2]}" if p[0] else "-"
    pc = f"{p[3]} ± {p[4]}" if p[0] else "-"
    act, cov = t["action_var_reduction_pct"], t["cov_reduction_pct"]
    return (
        f"| {t['mode']} | {t['beta_tag']} | {t['abbrev']} | {gp:.2f} | {p[0] or '-'} | "
        f"{act[0]:.2f} ± {act[1]:.2f} | {pa} | {cov[0]:.2f} ± {cov[1]:.2f} | {pc} |"
    )


def _structure_row(ab: str, s: dict[str, Any]) -> str:
    cm = "; ".join(f"{c['beta']:.3f} → {c['rho']:.4f}, {c['g_peak']:.2f}" for c in s["command_mode"]) or "-"
    return (
        f"| {ab} | {s['rho']:.4f} | {s['g_peak']:.2f} ({s['k_peak']}) | {s['paper_g_peak']} | "
        f"{s['kappa_v']:.1f} | {cm} |"
    )


def _lyapunov_rows(rows: list[dict[str, Any]]) -> list[str]:
    """One row per (scenario, noise, mode, condition, beta): the mean over seeds."""
    by: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault((r["abbrev"], r["noise_level"], r["mode"], r["condition"], r["beta"]), []).append(r)
    out = []
    for (ab, nl, mode, cond, beta), sel in sorted(by.items()):
        parts = [r["measured_noise_part"] for r in sel if r["measured_noise_part"] is not None]
        part = f"{np.mean(parts):.4g}" if parts else "- (no noise-0 run at this beta)"
        out.append(
            f"| {ab} | {nl:.2f} | {mode if cond != 'white' else 'white'} | {beta:.3f} | "
            f"{np.mean([r['measured_trace_sigma_x'] for r in sel]):.4g} | {part} | "
            f"{sel[0]['lyapunov_trace_sigma_x']:.4g} |"
        )
    return out


def _tables_md(c3: dict[str, Any]) -> list[str]:
    """Table IV at the highest noise, the loops' structure, and the Lyapunov predictions."""
    top = max(c3["plan"]["noise_levels"])
    st = c3["structure"]
    return (
        table_section(
            "### Table IV (noise 0.20, mean ± std across seeds; paper beside ours)",
            "mode | beta | scen. | G_peak ours | G_peak paper | action red. % | paper | cov red. % | paper",
        )
        + [_table4_row(t, st) for t in c3["table4"] if t["noise_level"] == top]
        + table_section(
            "### Closed-loop structure (linearised at hover; A_cl = plant RK4 map + policy Jacobian)",
            "scen. | rho | G_peak (k) | paper G_peak | kappa(V) | command mode: beta → rho, G_peak",
        )
        + [_structure_row(ab, s) for ab, s in st.items()]
        + table_section(
            "### Lyapunov prediction beside the measured covariance (mean over seeds)",
            "scen. | noise | mode | beta | measured tr Sigma_x | measured noise part | Lyapunov",
            "Measured noise-driven part = tr Sigma_x(noise) - tr Sigma_x(noise 0), same rollouts and "
            "condition; the prediction is the stationary dlyap of the linearised loop (a T-step rollout "
            "from a transient is not stationary, so expect the same order, not the same digits).",
        )
        + _lyapunov_rows(c3["lyapunov"])
    )


def ci3_markdown(c3: dict[str, Any]) -> list[str]:
    """The CI-3 section of report.md: Fig. 4 and Table IV beside the paper, structure, Lyapunov."""
    lines = _aggregate_md(c3) + _tables_md(c3)
    runs = c3["runs"]
    diffs = [
        r.get("max_abs_diff_vs_reference") for r in runs if r.get("max_abs_diff_vs_reference") is not None
    ]
    lines += [
        "",
        f"Graph runs: {sum(r['ok'] for r in runs)}/{len(runs)} ok; largest |state difference| against the "
        f"in-process fleet reference: {max(diffs) if diffs else 'n/a'}; bags under `{c3['bag_root']}`.",
        "",
    ]
    return lines


def ci3_figure(c3: dict[str, Any], out: Path) -> str:
    """Fig. 4: mean ± std (over seeds) reductions against noise, ours beside the paper's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, metric, idx, title in (
        (axes[0], "action_var_reduction_pct", 0, "applied-input variance reduction [%]"),
        (axes[1], "cov_reduction_pct", 1, "state-covariance reduction [%]"),
        (axes[2], "perturbation_var_reduction_pct", 0, "perturbation (u_app - u_pi) variance reduction [%]"),
    ):
        for a_mode, style in (("injection", "-"), ("command", "--")):
            for tag, color in (("paper", "tab:blue"), ("implied", "tab:green")):
                sel = [a for a in c3["aggregate"] if a["mode"] == a_mode and a["beta_tag"] == tag]
                if not sel:
                    continue
                ax.errorbar(
                    [a["noise_level"] for a in sel],
                    [a[metric]["mean"] for a in sel],
                    yerr=[a[metric]["std"] for a in sel],
                    fmt="o" + style,
                    color=color,
                    capsize=3,
                    label=f"{a_mode}, beta {paper.BETA if tag == 'paper' else 'implied'}",
                )
        levels = sorted(paper.CI3_REDUCTIONS)
        ax.plot(
            [0.0, *levels],
            [0.0, *[paper.CI3_REDUCTIONS[lv][idx] for lv in levels]],
            "s:",
            color="black",
            label="paper",
        )
        ax.set_xlabel("noise level (std, normalised units)")
        ax.set_title(title, fontsize=9)
        lo = min([0.0] + [a[metric]["mean"] for a in c3["aggregate"] if np.isfinite(a[metric]["mean"])])
        if lo < -60:  # keep the paper's range readable; say what is off scale
            ax.set_ylim(-60, 100)
            ax.text(0.02, 0.03, f"off scale: down to {lo:.0f}%", transform=ax.transAxes, fontsize=7)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path = out / "ci3_fig4.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name
