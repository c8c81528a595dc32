"""``synthetic``: CI-1 and CI-2 on every synthetic family, with the paper's figures beside ours.

    ros2 run planar_quad_eval synthetic --out DIR [--quick] [--seed 0]

Writes ci1.json, ci2.json (each family in full, every beta reading and filter start, and which
convention reproduces which Table II figure), ci1.png (tr Sigma_x and G_peak against kappa(V)),
ci2.png, and prints Table II as Markdown.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from analyzer_node.jsonio import write_json
from planar_quad_eval.synthetic_report import figures, run_synthetic, table2_markdown


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="synthetic", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--quick", action="store_true", help="64 rollouts instead of 512, 200 bootstrap resamples"
    )
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    syn = run_synthetic(args.quick, args.seed)
    write_json(args.out / "ci1.json", {"family_specs": syn["families"], **syn["ci1"]})
    write_json(args.out / "ci2.json", {"family_specs": syn["families"], **syn["ci2"]})
    print("\n".join(table2_markdown(syn)))
    figures(syn, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
