"""What every protocol's command line shares: one argument set (``--out``, ``--quick``,
``--jobs``, ``--backend``, ``--address``, ``--seeds``), one check of it (the output folder, the
address rule), one rule for Ctrl-C and an unreachable cluster, and the record a protocol hands
``run_suite``. No rclpy.

>>> args = parse("sweep", "the sweep", "a small version", ["--out", "runs/x", "--address", "HOST:6379",
...              "--seeds", "0", "7"])  # the shared set (and each protocol's own options)
>>> refusals(args)  # --jobs/--address, the protocol's own checks, then the output folder
["--address 'HOST:6379' is for --backend ray"]
>>> seeds_of(args), args.prog
({'seeds': [0, 7]}, 'sweep')
>>> guarded("sweep", args.out, lambda: 0)  # body's status; 130 on Ctrl-C, 2 when unreachable
0
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planar_quad_common.outputs import output_folder_refusal
from planar_quad_common.protocol import U32_MAX
from planar_quad_eval.graph.contracts import BACKENDS, Backend, RunRow, failed_or_differing


def seed(text: str) -> int:
    """A seed of the command line: an integer in [0, 2^32 - 1]."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= U32_MAX:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer in [0, {U32_MAX}]")
    return value


def add_arguments(
    ap: argparse.ArgumentParser, quick_help: str, out_default: str | None = None, graph: bool = True
) -> None:
    """The shared arguments: ``--out`` (required unless ``out_default`` names the default),
    ``--quick``; with ``graph``, ``--jobs``, ``--backend``, ``--address`` and ``--seeds``. The
    parser's ``prog`` becomes ``args.prog`` (what warnings and errors are prefixed with)."""
    ap.set_defaults(prog=ap.prog)
    if out_default is None:
        ap.add_argument("--out", type=Path, required=True, help="output folder (new or empty)")
    else:
        ap.add_argument("--out", type=Path, default=None, help=f"output folder (default: {out_default})")
    ap.add_argument("--quick", action="store_true", help=quick_help)
    if not graph:
        return
    ap.add_argument(
        "--jobs",
        type=int,
        default=2,
        help="graph workers, i.e. graph runs at a time (default 2, one per core)",
    )
    ap.add_argument(
        "--backend",
        choices=list(BACKENDS),
        default="local",
        help="where the graph workers run: local (this machine, the default) or ray (one Ray actor "
        "per worker; docs/workers.md)",
    )
    ap.add_argument(
        "--address",
        default=None,
        help="--backend ray: the cluster to join (e.g. HEAD:6379; default: RAY_ADDRESS, else a new "
        "local cluster); refused at once when nothing answers there",
    )
    ap.add_argument(
        "--seeds",
        type=seed,
        nargs="+",
        default=None,
        help="the rollout seeds of every graph run (default: the protocol's, 0 1 2; --quick 0 1)",
    )


def argument_refusal(args: argparse.Namespace) -> str | None:
    """Why ``--jobs`` or ``--address`` cannot run (an address is for ``--backend ray``), or None."""
    jobs = getattr(args, "jobs", 1)
    if jobs < 1:
        return f"--jobs must be >= 1, got {jobs}"
    address = getattr(args, "address", None)
    if address is not None and args.backend != "ray":
        return f"--address {address!r} is for --backend ray"
    return None


def parse(
    prog: str,
    doc: str,
    quick_help: str,
    argv: list[str] | None,
    *own: Callable[[argparse.ArgumentParser], None],
    graph: bool = True,
) -> argparse.Namespace:
    """A protocol's command line: the shared arguments (:func:`add_arguments`), then each of
    ``own``'s (the protocol's options), parsed from ``argv``; ``doc``'s first line describes it."""
    ap = argparse.ArgumentParser(prog=prog, description=doc.splitlines()[0])
    add_arguments(ap, quick_help, graph=graph)
    for add in own:
        add(ap)
    return ap.parse_args(argv)


def refusals(
    args: argparse.Namespace,
    problems: Callable[[argparse.Namespace], list[str]] | None = None,
    out: Path | None = None,
) -> list[str]:
    """Why the command line cannot run, in the order every protocol checks: ``--jobs`` and
    ``--address`` (:func:`argument_refusal`), the protocol's own ``problems`` (e.g. a trained
    policy it needs), then the output folder (``out``, default ``args.out``; made here when
    missing, refused when it holds anything). Empty: it can run."""
    bad = argument_refusal(args)
    if bad:
        return [bad]
    found = problems(args) if problems is not None else []
    if found:
        return found
    folder = output_folder_refusal(out if out is not None else args.out)
    return [folder] if folder else []


def error(prog: str, *problems: str) -> int:
    """Each problem on its own ``<prog>: error:`` line; exit status 2."""
    for p in problems:
        print(f"{prog}: error: {p}", file=sys.stderr)
    return 2


def guarded(prog: str, out: Path, body: Callable[[], int]) -> int:
    """``body()``'s status, or the one rule every protocol command line follows: Ctrl-C stops
    every graph worker (the backend's close) and exits 130 naming what is kept; a cluster that
    cannot be reached (or refuses this client) exits 2 with the reason."""
    try:
        return body()
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; no report written (runs done so far: {out})", file=sys.stderr)
        return 130
    except ConnectionError as exc:
        return error(prog, str(exc))


def on_backend(
    prog: str, args: argparse.Namespace, make: Callable[..., Backend], body: Callable[[Backend], int]
) -> int:
    """``body(backend)``'s status on the backend the command line names (``make``:
    :func:`planar_quad_eval.graph.backends.make_backend`), closed after it whatever happens (every
    graph worker stopped, also on Ctrl-C), under :func:`guarded`'s rule."""

    def run() -> int:
        backend = make(args.backend, args.jobs, args.out / "workers", args.address)
        try:
            return body(backend)
        finally:
            backend.close()

    return guarded(prog, args.out, run)


def status_of(prog: str, rows: list[RunRow[Any]]) -> int:
    """1, naming them, when a graph run failed or differs from the in-process reference; else 0."""
    failed = failed_or_differing(rows)
    if failed:
        print(f"{prog}: FAILED or differing from the reference: {failed}", file=sys.stderr)
    return 1 if failed else 0


def seeds_of(args: argparse.Namespace) -> dict[str, Any]:
    """The plan keywords ``--seeds`` sets (none when it is not given)."""
    return {"seeds": list(args.seeds)} if getattr(args, "seeds", None) else {}


@dataclass
class Outcome:
    """What a protocol hands ``run_suite``: the report sections it adds (key: JSON), the figures
    it drew (paths relative to the suite's folder) and its exit status (1: a graph run failed or
    differs from the in-process reference)."""

    sections: dict[str, Any] = field(default_factory=dict)
    figures: list[str] = field(default_factory=list)
    status: int = 0


@dataclass(frozen=True)
class SuiteProtocol:
    """A protocol as ``run_suite`` runs it: the ``--only`` keys it answers, whether it needs graph
    workers, its own arguments, its checks before anything runs, its run and its report part."""

    keys: tuple[str, ...]
    graph: bool
    run: Callable[[argparse.Namespace, Path, Any], Outcome]
    markdown: Callable[[dict[str, Any]], list[str]]
    add_arguments: Callable[[argparse.ArgumentParser], None] = lambda ap: None
    problems: Callable[[argparse.Namespace], list[str]] = lambda args: []

    def wanted(self, only: list[str]) -> bool:
        return any(k in only for k in self.keys)


def sections(report: dict[str, Any], prefix: str) -> Iterator[dict[str, Any]]:
    """The report's sections whose key is ``prefix`` or starts with ``prefix_`` (``ci3``,
    ``ci3_matched``), in report order."""
    for k, v in report.items():
        if k == prefix or k.startswith(prefix + "_"):
            yield v
