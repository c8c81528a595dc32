"""``recover``: rewrite what is still readable of a damaged bag into a new, valid bag.

    ros2 run analyzer_node recover BAG OUT

For a recorder that was killed (no metadata.yaml, last chunk cut off) or a truncated or
corrupt .mcap. The damaged bag is left as it is.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from analyzer_node.bag import BagError, recover_bag


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="recover", description=__doc__.splitlines()[0])
    ap.add_argument("bag", type=Path)
    ap.add_argument("out", type=Path)
    args = ap.parse_args(argv)
    try:
        result = recover_bag(args.bag, args.out)
    except BagError as exc:
        print(f"recover: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result))
    if not result["recovered"]:
        print(f"recover: error: nothing readable in {str(args.bag)!r}: {result['error']}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
