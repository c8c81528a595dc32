"""``synthetic``: CI-1 and CI-2 on every synthetic family, with the paper's figures beside ours
(also ``run_suite --only ci1 ci2``).

    ros2 run planar_quad_eval synthetic --out DIR [--quick] [--seed 0]

Writes ci1.json, ci2.json (each family in full, every beta reading and filter start, and which
convention reproduces which Table II figure), ci1.png (tr Sigma_x and G_peak against kappa(V)),
ci2.png, and prints Table II as Markdown. Exit 2 on a refused command line.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from analyzer_node.reporting.jsonio import write_json
from planar_quad_eval import paper
from planar_quad_eval.protocols import common
from planar_quad_eval.protocols.synthetic.report import figures, table2_markdown
from planar_quad_eval.protocols.synthetic.summary import run_synthetic

QUICK_HELP = "64 rollouts instead of 512, 200 bootstrap resamples"


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The synthetic protocols' own option: the Monte Carlo seed."""
    ap.add_argument(
        "--seed", type=common.seed, default=0, help="synthetic Monte Carlo seed, in [0, 2^32 - 1]"
    )


def run(args: argparse.Namespace, out: Path, backend: Any = None) -> common.Outcome:
    """CI-1 and/or CI-2 (as ``--only`` asks) on every synthetic family, with Fig. 2 and 3."""
    syn = run_synthetic(args.quick, args.seed)
    result = common.Outcome(
        {"synthetic_families": syn["families"], "reproducing_family": syn["reproducing_family"]}
    )
    for key in ("ci1", "ci2"):
        if key in getattr(args, "only", ("ci1", "ci2")):
            result.sections[key] = syn[key]
    result.figures = figures(syn, out)
    fam = syn["reproducing_family"]
    c1, rep = syn["ci1"]["families"][fam], syn["ci2"]["families"][fam]["reproduction"]
    best = rep["combinations"][0]
    print(
        f"CI-1 ({fam}): corr(kappa, tr Sigma) = {c1['corr_trace']:.3f}, corr(kappa, G_peak) = "
        f"{c1['corr_gpeak']:.3f} (paper {paper.CI1_CORR_TRACE}, {paper.CI1_CORR_GPEAK}); CI-2 ({fam}): "
        f"{best['figures_reproduced']} of {rep['of']} Table II figures under {best['convention']}"
    )
    return result


def suite_markdown(report: dict[str, Any]) -> list[str]:
    """run_suite's CI-1/CI-2 part: Table II and the correlations, beside the paper's."""
    if "ci1" not in report and "ci2" not in report:
        return []
    syn = {
        "families": report["synthetic_families"],
        "ci1": report.get("ci1") or {"families": {}, "paper": {}},
        "ci2": report.get("ci2") or {"families": {}},
    }
    return table2_markdown(syn)


PROTOCOL = common.SuiteProtocol(
    keys=("ci1", "ci2"), graph=False, run=run, markdown=suite_markdown, add_arguments=add_arguments
)


def main(argv: list[str] | None = None) -> int:
    args = common.parse("synthetic", __doc__, QUICK_HELP, argv, add_arguments, graph=False)
    refused = common.refusals(args)
    if refused:
        return common.error("synthetic", *refused)
    syn = run_synthetic(args.quick, args.seed)
    write_json(args.out / "ci1.json", {"family_specs": syn["families"], **syn["ci1"]})
    write_json(args.out / "ci2.json", {"family_specs": syn["families"], **syn["ci2"]})
    print("\n".join(table2_markdown(syn)))
    figures(syn, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
