"""``report_diff``: are two report.json files the same numbers, to the last bit?

    ros2 run planar_quad_eval report_diff A/report.json B/report.json [--ignore KEY ...] [--rel-tol R]

Walks both JSON trees and compares every number exactly (``NaN`` and ``null`` are the same
missing value), or within a relative tolerance ``R`` for a deliberate change of rounding; what
differs by nature between two runs is left out: wall times, dates, the machine, bag and log
paths, domain IDs. Prints each differing path with both values, the paths only one side has and
the largest relative difference; exit code 0 when every number shared is equal (within ``R``),
1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: Keys whose values differ between two runs of the same computation.
VOLATILE = {
    "wall_s",
    "graph_wall_s",
    "analysis_wall_s",
    "started",
    "machine",
    "backend",
    "bag",
    "bags",
    "bag_root",
    "domain",
    "figures",
    "exit_codes",
    "error",
    "logs",
}


def _leaves(v: Any, path: str, ignore: set[str]) -> Iterator[tuple[str, Any]]:
    if isinstance(v, dict):
        for k, x in v.items():
            if k not in ignore:
                yield from _leaves(x, f"{path}.{k}" if path else str(k), ignore)
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from _leaves(x, f"{path}[{i}]", ignore)
    else:
        yield path, v


def _number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _same(a: Any, b: Any, rel_tol: float = 0.0) -> bool:
    def missing(x: Any) -> bool:
        return x is None or (isinstance(x, float) and math.isnan(x))

    if missing(a) or missing(b):
        return missing(a) and missing(b)
    if _number(a) and _number(b):
        return a == b or math.isclose(a, b, rel_tol=rel_tol, abs_tol=0.0)
    return bool(a == b and type(a) is type(b))


def largest_relative(a: Any, b: Any, ignore: set[str]) -> tuple[float, str]:
    """The largest ``|x - y| / max(|x|, |y|)`` over the numbers both trees have, and where."""
    la, lb = dict(_leaves(a, "", ignore)), dict(_leaves(b, "", ignore))
    best, where = 0.0, ""
    for p, x in la.items():
        y = lb.get(p)
        if _number(x) and _number(y) and x != y and math.isfinite(x) and math.isfinite(y):
            r = abs(x - y) / max(abs(x), abs(y))
            if r > best:
                best, where = r, p
    return best, where


def diff(a: Any, b: Any, ignore: set[str], rel_tol: float = 0.0) -> tuple[list[str], list[str]]:
    """``(differences, one-sided paths)`` between two JSON values."""
    la, lb = dict(_leaves(a, "", ignore)), dict(_leaves(b, "", ignore))
    differ = [f"{p}: {la[p]!r} != {lb[p]!r}" for p in la if p in lb and not _same(la[p], lb[p], rel_tol)]
    only = [f"only in the first: {p}" for p in la if p not in lb] + [
        f"only in the second: {p}" for p in lb if p not in la
    ]
    return differ, only


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="report_diff", description=__doc__.splitlines()[0])
    ap.add_argument("first", type=Path)
    ap.add_argument("second", type=Path)
    ap.add_argument("--ignore", nargs="*", default=[], help="more keys to leave out")
    ap.add_argument(
        "--rel-tol",
        type=float,
        default=0.0,
        help="numbers within this relative difference count as equal (default 0: bit for bit)",
    )
    args = ap.parse_args(argv)
    if not (args.rel_tol >= 0.0):
        ap.error(f"--rel-tol {args.rel_tol}: expected a relative tolerance >= 0")
    try:
        a, b = (json.loads(p.read_text()) for p in (args.first, args.second))
    except (OSError, json.JSONDecodeError) as exc:
        print(f"report_diff: error: {exc}", file=sys.stderr)
        return 2
    ignore = VOLATILE | set(args.ignore)
    differ, only = diff(a, b, ignore, args.rel_tol)
    for line in differ + only:
        print(line)
    n = sum(1 for _ in _leaves(a, "", ignore))
    tol = f" beyond a relative {args.rel_tol:g}" if args.rel_tol else ""
    print(f"report_diff: {n} values compared, {len(differ)} differ{tol}, {len(only)} on one side only")
    rel, where = largest_relative(a, b, ignore)
    if rel:
        print(f"report_diff: largest relative difference {rel:.3g} at {where}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
