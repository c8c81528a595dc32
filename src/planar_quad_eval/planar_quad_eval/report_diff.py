"""``report_diff``: are two report.json files the same numbers, to the last bit?

    ros2 run planar_quad_eval report_diff A/report.json B/report.json [--ignore KEY ...]

Walks both JSON trees and compares every number exactly (``NaN`` and ``null`` are the same
missing value); what differs by nature between two runs is left out: wall times, dates, the
machine, bag and log paths, domain IDs. Prints each differing path with both values, and the
paths only one side has; exit code 0 when every number shared is equal, 1 otherwise.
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


def _same(a: Any, b: Any) -> bool:
    def missing(x: Any) -> bool:
        return x is None or (isinstance(x, float) and math.isnan(x))

    if missing(a) or missing(b):
        return missing(a) and missing(b)
    return bool(a == b and type(a) is type(b)) or (
        isinstance(a, int | float) and isinstance(b, int | float) and not isinstance(a, bool) and a == b
    )


def diff(a: Any, b: Any, ignore: set[str]) -> tuple[list[str], list[str]]:
    """``(differences, one-sided paths)`` between two JSON values."""
    la, lb = dict(_leaves(a, "", ignore)), dict(_leaves(b, "", ignore))
    differ = [f"{p}: {la[p]!r} != {lb[p]!r}" for p in la if p in lb and not _same(la[p], lb[p])]
    only = [f"only in the first: {p}" for p in la if p not in lb] + [
        f"only in the second: {p}" for p in lb if p not in la
    ]
    return differ, only


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="report_diff", description=__doc__.splitlines()[0])
    ap.add_argument("first", type=Path)
    ap.add_argument("second", type=Path)
    ap.add_argument("--ignore", nargs="*", default=[], help="more keys to leave out")
    args = ap.parse_args(argv)
    try:
        a, b = (json.loads(p.read_text()) for p in (args.first, args.second))
    except (OSError, json.JSONDecodeError) as exc:
        print(f"report_diff: error: {exc}", file=sys.stderr)
        return 2
    differ, only = diff(a, b, VOLATILE | set(args.ignore))
    for line in differ + only:
        print(line)
    n = sum(1 for _ in _leaves(a, "", VOLATILE | set(args.ignore)))
    print(f"report_diff: {n} values compared, {len(differ)} differ, {len(only)} on one side only")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
