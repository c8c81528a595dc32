"""CI-1 and CI-2's report: Table II beside the paper's under each convention, and Figs. 2-3
(:func:`planar_quad_eval.protocols.synthetic.summary.run_synthetic` computes them). No rclpy."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def table2_markdown(syn: dict[str, Any]) -> list[str]:
    """Table II: the paper's figures beside each family under each convention, and what
    reproduces them."""
    p1, lines = syn["ci1"]["paper"], ["## Table II: CI-1 and CI-2 (paper beside ours)", ""]
    for key, fam in syn["families"].items():
        c1, c2 = syn["ci1"]["families"][key], syn["ci2"]["families"][key]
        rep = c2["reproduction"]
        lines += [
            f"### Family `{key}`: {fam['label']}",
            "",
            f"Lambda = diag{tuple(fam['lambda'])}, S(alpha) = exp(alpha N), G = {fam['g']}, sigma = "
            f"{fam['sigma']}, x0 = 0, T = {fam['horizon']}, {c1['rollouts']} rollouts, CI-2 at alpha = "
            f"{fam['ci2_alpha']:g}; eigenvalues vary by at most {c1['eigenvalues_spread']:.1e} over "
            f"the sweep, rho by {c1['rho_spread']:.1e}. Why: {fam['why']}.",
            "",
            "| CI-1 | paper | ours [95 % CI] | reproduced |",
            "|---|---|---|---|",
        ]
        for r in c1["reproduction"]:
            pci = p1["corr_gpeak_ci"] if r["definition"] == "corr_gpeak" else p1["corr_trace_ci"]
            yes = "yes" if r["reproduces"] else "no"
            lines.append(
                f"| {r['figure']} ({r['definition']}) | {r['paper']} [{pci[0]}, {pci[1]}] | "
                f"{r['ours']:.3f} [{r['ci95'][0]:.3f}, {r['ci95'][1]:.3f}] | {yes} |"
            )
        lines += ["", "| CI-2 figure | paper | convention | definition | ours | z | reproduced |"]
        lines.append("|---|---|---|---|---|---|---|")
        for r in rep["figures"]:
            z = "-" if r["z"] is None else f"{r['z']:+.2f}"
            lines.append(
                f"| {r['figure']} | {r['paper']} | {r['convention']} | {r['definition']} | {_fmt(r['ours'])} "
                f"| {z} | {'yes' if r['reproduces'] else 'no'} |"
            )
        best = rep["combinations"][0]
        lines += [
            "",
            f"Best combination: beta reading/start `{best['convention']}`, action variance "
            f"`{best['action_var']}`, tr Sigma_x `{best['trace_sigma_x']}`: {best['figures_reproduced']} of "
            f"{rep['of']} CI-2 figures reproduced"
            + (f" (missed: {', '.join(best['missed'])})." if best["missed"] else "."),
            "",
        ]
    lines += [
        f"Beta readings: {syn['ci2']['beta_readings']} (the Eq.'s beta). Tolerance: "
        "|ours - paper| <= 1.96 sqrt(2) SE + half a printed unit (two independent estimates by the "
        "same protocol); exact values 1.96 SE of the ensemble estimate. Diagnostic only: the beta "
        f"whose white-noise ratio alone gives 0.00317/0.0399 is {syn['ci2']['implied_beta_diagnostic']:.4f}.",
        "",
    ]
    return lines


def figures(syn: dict[str, Any], out: Path) -> list[str]:
    """ci1.png (Fig. 2) and ci2.png (Fig. 3) of every family into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fams = list(syn["families"])
    fig, axes = plt.subplots(len(fams), 2, figsize=(9, 3.2 * len(fams)), squeeze=False)
    for row, key in enumerate(fams):
        c1 = syn["ci1"]["families"][key]
        axes[row, 0].plot(c1["kappa_v"], c1["trace_sigma"], "o-", label="time average")
        axes[row, 0].plot(c1["kappa_v"], c1["trace_sigma_ensemble"], "s-", label="ensemble at T")
        axes[row, 0].plot(c1["kappa_v"], c1["trace_sigma_stationary"], "--", label="dlyap")
        axes[row, 0].set_ylabel("tr(Sigma_x)")
        axes[row, 0].legend(fontsize=7)
        axes[row, 0].set_title(f"{key}: CI-1 covariance (corr {c1['corr_trace']:.3f})", fontsize=9)
        axes[row, 1].plot(c1["kappa_v"], c1["g_peak"], "o-", color="tab:red")
        axes[row, 1].set_ylabel("G_peak")
        axes[row, 1].set_title(f"{key}: CI-1 peak gain (corr {c1['corr_gpeak']:.3f})", fontsize=9)
        for ax in axes[row]:
            ax.set_xlabel("kappa(V)")
    fig.tight_layout()
    fig.savefig(out / "ci1.png", dpi=110)
    plt.close(fig)
    metrics = ("action_var_ensemble", "trace_sigma_x_ensemble", "j_peak")
    fig, axes = plt.subplots(len(fams), 3, figsize=(11, 3.2 * len(fams)), squeeze=False)
    for row, key in enumerate(fams):
        conv = syn["ci2"]["families"][key]["conventions"]
        for ax, m in zip(axes[row], metrics, strict=True):
            names = list(conv)
            ax.bar(
                range(len(names) + 1),
                [conv[names[0]]["white"][m]] + [conv[c]["filtered"][m] for c in names],
                color=["tab:red"] + ["tab:blue"] * len(names),
            )
            ax.set_xticks(range(len(names) + 1), ["white", *names], rotation=30, fontsize=7)
            ax.set_title(f"{key}: CI-2 {m}", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "ci2.png", dpi=110)
    plt.close(fig)
    return ["ci1.png (Fig. 2)", "ci2.png (Fig. 3)"]
