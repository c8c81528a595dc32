"""CI-3's report: its Markdown tables (Fig. 4's aggregate, Table IV, structure, the Lyapunov
predictions, the two-share fit) and Fig. 4, with the paper's figure beside ours."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.reporting.markdown import table_section
from planar_quad_eval import paper
from planar_quad_eval.protocols.common import sections


def _pm(d: dict[str, Any]) -> str:
    return f"{d['mean']:.2f} ± {d['std']:.2f}"


def suite_markdown(report: dict[str, Any]) -> list[str]:
    """run_suite's CI-3 part: every policy set's tables (``ci3``, ``ci3_matched``)."""
    lines: list[str] = []
    for c3 in sections(report, "ci3"):
        lines += ci3_markdown(c3)
    return lines


def _aggregate_md(c3: dict[str, Any]) -> list[str]:
    plan = c3["plan"]
    lines = [
        "",
        f"## CI-3: planar quadrotor through the node graph ({plan.get('policy_set', 'nominal')} policies)",
        "",
        f"{len(plan['scenarios'])} scenarios x noise {plan['noise_levels']} x seeds {plan['seeds']} x "
        f"{plan['rollouts']} rollouts x T = {plan['horizon']}, policy `{plan['policy']}` "
        f"({_policy_set_text(plan.get('policy_set', 'nominal'))}), lockstep, "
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


def _policy_set_text(policy_set: str) -> str:
    if policy_set == "matched":
        return "each plant its own PPO policy, payload mismatch the nominal one"
    return "the nominal-hover PPO policy on every plant"


def _rms_md(c3: dict[str, Any]) -> list[str]:
    """The paper's other CI-3 quantities: state, position, pitch and control RMS reductions."""
    lines = table_section(
        "### RMS figures (the paper lists them for CI-3; reductions in %, mean ± std across seeds)",
        "mode | beta | noise | full-state RMS | position RMS | pitch RMS | control RMS",
    )
    for a in c3["aggregate"]:
        lines.append(
            f"| {a['mode']} | {a['beta']:.3f} ({a['beta_tag']}) | {a['noise_level']:.2f} | "
            f"{_pm(a['state_rms_reduction_pct'])} | {_pm(a['position_rms_reduction_pct'])} | "
            f"{_pm(a['pitch_rms_reduction_pct'])} | {_pm(a['control_rms_reduction_pct'])} |"
        )
    return lines


def _fit_text(f: dict[str, Any]) -> str:
    if "error" in f:
        return f"- ({f['error']})"
    spread = f.get("r_across_seeds")
    sp = f" (seeds {spread[0]:.3f} ± {spread[1]:.3f})" if spread else ""
    text = (
        f"r {f['r']:.3f}{sp}, k {f['k']:.3g}, beta equiv. {f['beta_equivalent']:.3f}, "
        f"max residual {f['max_abs_residual_pct']:.2f} pp"
    )
    return text if f.get("describes_data", True) else f"does not fit ({text})"


def _two_share_md(c3: dict[str, Any]) -> list[str]:
    """The two-share fit R(s) = (1 - r) k s^2 / (1 + k s^2), paper and ours."""
    ts = c3.get("two_share")
    if not ts:
        return []
    lines = table_section(
        "### Two-share reading: one filter at every noise level (planar_quad_eval.protocols.ci3.two_share)",
        "source | mode | beta | action var: fit | cov: fit | noise-independent share: fitted / measured",
        "R(s) = (1 - r) k s^2 / (1 + k s^2): a noise-independent share of the action variance (the "
        "policy's answer to the initial state) and a noise-driven share scaled by one ratio r; "
        "measured share = V_white(noise 0) / V_white(s) of the same rollouts.",
    )
    p = ts["paper"]
    share = ", ".join(
        f"{s:g}: {v:.3f}"
        for s, v in zip(p["action_var"]["levels"], p["action_var"]["noise_independent_share"], strict=True)
    )
    lines.append(
        f"| paper | injection | 0.85 | {_fit_text(p['action_var'])} | {_fit_text(p['cov'])} | {share} / - |"
    )
    for e in ts["ours"]:
        f = e["action_var"]
        fitted = f.get("noise_independent_share") or []
        meas = e["measured_noise_independent_share"]
        pairs = ", ".join(
            f"{lv:g}: {fs:.3f} / {meas.get(f'{lv:g}', {}).get('mean', float('nan')):.3f}"
            for lv, fs in zip(f.get("levels", []), fitted, strict=True)
        ) or ", ".join(f"{k}: - / {v['mean']:.3f}" for k, v in meas.items())
        lines.append(
            f"| ours | {e['mode']} | {e['beta']:.3f} ({e['beta_tag']}) | {_fit_text(f)} | "
            f"{_fit_text(e['cov'])} | {pairs} |"
        )
    diag = ", ".join(f"{k}: {v:.3f}" for k, v in ts["implied_beta_per_level_diagnostic"].items())
    lines += [
        "",
        f"Diagnostic only (not a protocol condition): the per-level betas the paper's "
        f"action-variance reductions would imply if they were the filter's white-noise ratio alone: {diag}.",
    ]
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
    cm = (
        "; ".join(
            f"{c['beta']:.3f} → {c['rho']:.4f}, "
            + (f"{c['g_peak']:.2f}" if c.get("g_peak") is not None else "unstable (linearised)")
            for c in s["command_mode"]
        )
        or "-"
    )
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
            + (
                f"{sel[0]['lyapunov_trace_sigma_x']:.4g} |"
                if sel[0]["lyapunov_trace_sigma_x"] is not None
                else "- (linearised loop unstable) |"
            )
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
    lines = _aggregate_md(c3) + _rms_md(c3) + _two_share_md(c3) + _tables_md(c3)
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
    for r in runs:
        for why in r.get("retried_because", []):
            lines.append(f"- {r['name']}: started again after a start-up failure ({why})")
        for w in r.get("warnings", []):
            lines.append(f"- {r['name']}: {w} (its stack at the kill is in its log)")
    return lines


def ci3_figure(c3: dict[str, Any], out: Path, policy_set: str = "nominal") -> str:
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
            for tag, color in (("stated", "tab:blue"), ("retention", "tab:green")):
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
                    label=f"{a_mode}, beta {paper.BETA_READINGS[tag]} ({tag})",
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
    path = out / ("ci3_fig4.png" if policy_set == "nominal" else f"ci3_fig4_{policy_set}.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name
