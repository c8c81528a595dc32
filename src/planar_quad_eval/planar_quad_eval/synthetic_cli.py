"""``synthetic``: CI-1 and CI-2 on the synthetic family, with the paper's figures beside ours.

    ros2 run planar_quad_eval synthetic --out DIR [--quick] [--seed 0]

Writes ci1.json, ci2.json, ci1.png (tr Sigma_x and G_peak against kappa(V)), ci2.png and
prints Markdown tables. CI-2 runs at beta = 0.85 (the paper's equation) and at the beta that
the paper's reported action-variance reduction implies (white-noise ratio beta / (2 - beta)).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from planar_quad_eval import paper
from planar_quad_eval.synthetic_protocols import ALPHAS, beta_for_variance_ratio, run_ci1, run_ci2


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="synthetic", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--quick", action="store_true", help="64 rollouts instead of 512, 200 bootstrap resamples"
    )
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rollouts, n_boot = (64, 200) if args.quick else (512, 2000)
    args.out.mkdir(parents=True, exist_ok=True)
    ci1 = run_ci1(args.seed, rollouts=rollouts, alphas=ALPHAS, n_boot=n_boot)
    implied = beta_for_variance_ratio(paper.CI2_ACTION_VAR[1] / paper.CI2_ACTION_VAR[0])
    ci2 = {f"{b:.4f}": run_ci2(b, args.seed, rollouts=rollouts, n_boot=n_boot) for b in (paper.BETA, implied)}
    (args.out / "ci1.json").write_text(
        json.dumps(
            {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(ci1).items()}, indent=1
        )
    )
    (args.out / "ci2.json").write_text(json.dumps(ci2, indent=1))
    print("| CI-1 | ours | paper |\n|---|---|---|")
    print(
        f"| corr(kappa, tr Sigma) | {ci1.corr_trace:.3f} [{ci1.corr_trace_ci[0]:.3f}, "
        f"{ci1.corr_trace_ci[1]:.3f}] | "
        f"{paper.CI1_CORR_TRACE} [{paper.CI1_CORR_TRACE_CI[0]}, {paper.CI1_CORR_TRACE_CI[1]}] |"
    )
    print(
        f"| corr(kappa, G_peak) | {ci1.corr_gpeak:.3f} [{ci1.corr_gpeak_ci[0]:.3f}, "
        f"{ci1.corr_gpeak_ci[1]:.3f}] | "
        f"{paper.CI1_CORR_GPEAK} |"
    )
    print(f"| rho over the sweep | {ci1.rho.min():.6f} .. {ci1.rho.max():.6f} | 0.93 |\n")
    print(
        "| CI-2 (white -> filtered) | beta | action var | tr Sigma_x | J_peak | G_peak "
        "|\n|---|---|---|---|---|---|"
    )
    print(
        f"| paper | 0.85 (stated) | {paper.CI2_ACTION_VAR[0]} -> {paper.CI2_ACTION_VAR[1]} | "
        f"{paper.CI2_TRACE_SIGMA_X[0]} -> "
        f"{paper.CI2_TRACE_SIGMA_X[1]} | {paper.CI2_J_PEAK[0]} -> {paper.CI2_J_PEAK[1]} | "
        f"{paper.CI2_G_PEAK[0]} -> {paper.CI2_G_PEAK[1]} |"
    )
    for key, r in ci2.items():
        w, f = r["white"], r["filtered"]
        print(
            f"| ours | {key} | {w['action_var']:.4g} -> {f['action_var']:.4g} "
            f"({r['action_var_reduction_pct']:.1f}%) | "
            f"{w['trace_sigma_x']:.4g} -> {f['trace_sigma_x']:.4g} "
            f"({r['trace_sigma_x_reduction_pct']:.1f}%) | "
            f"{w['j_peak']:.4g} -> {f['j_peak']:.4g} | {w['g_peak']:.3f} -> {f['g_peak']:.3f} |"
        )
    figures(ci1, ci2, args.out)
    return 0


def figures(ci1, ci2: dict, out: Path) -> None:
    """ci1.png (paper Fig. 2) and ci2.png (Fig. 3) into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    axes[0].plot(ci1.kappa_v, ci1.trace_sigma, "o-")
    axes[0].set_xlabel("kappa(V)")
    axes[0].set_ylabel("mean tr(Sigma_x)")
    axes[0].set_title(f"CI-1 covariance, rho = 0.93 (corr {ci1.corr_trace:.3f})", fontsize=9)
    axes[1].plot(ci1.kappa_v, ci1.g_peak, "o-", color="tab:red")
    axes[1].set_xlabel("kappa(V)")
    axes[1].set_ylabel("G_peak")
    axes[1].set_title(f"CI-1 peak gain (corr {ci1.corr_gpeak:.3f})", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "ci1.png", dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.2))
    for ax, m in zip(axes, ("action_var", "trace_sigma_x", "j_peak"), strict=True):
        for i, (key, r) in enumerate(ci2.items()):
            ax.bar([3 * i, 3 * i + 1], [r["white"][m], r["filtered"][m]], color=["tab:red", "tab:blue"])
            ax.text(3 * i + 0.5, 0, f"beta {float(key):.2f}", ha="center", va="bottom", fontsize=7)
        ax.set_xticks([])
        ax.set_title(f"CI-2 {m} (red white, blue filtered)", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "ci2.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
