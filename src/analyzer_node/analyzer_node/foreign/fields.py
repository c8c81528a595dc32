"""Numeric fields of any decoded message by path, no rclpy: field paths name numeric leaves with
dots and indices (``twist.twist.linear.x``, ``data[2]``); a path ending at a sub-message or an
array takes every numeric leaf under it, in definition order. Used on the messages of foreign
bags (:mod:`analyzer_node.foreign.read`)."""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import numpy as np

from analyzer_node.bag.errors import BagError

_STEP = re.compile(r"^([A-Za-z_]\w*)(?:\[(\d+)\])?$")
_LEAF = re.compile(r"^(.*?)(?:\[(\d+)\])?$")  # a leaf path: its base and its last index
_NAME = re.compile(r"^[A-Za-z_]\w*$")


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)


def _fields_of(msg: Any) -> list[str]:
    slots = getattr(msg, "__slots__", None) or getattr(msg, "__dataclass_fields__", None)
    if slots is None:
        return [k for k in vars(msg) if not k.startswith("_")] if hasattr(msg, "__dict__") else []
    return [s.lstrip("_") for s in slots if not s.startswith("__")]


def leaves(msg: Any, prefix: str = "", skip_meta: bool = True) -> list[str]:
    """Every numeric leaf path under ``msg`` in definition order (headers, stamps and
    covariances left out when ``skip_meta``)."""
    out: list[str] = []
    for name in _fields_of(msg):
        if skip_meta and (name in ("header", "stamp") or "covariance" in name):
            continue
        v = getattr(msg, name, None)
        path = f"{prefix}{name}"
        if _is_number(v):
            out.append(path)
        elif isinstance(v, list | tuple | np.ndarray):
            arr = np.asarray(v)
            if arr.dtype.kind in "iuf":
                out += [f"{path}[{i}]" for i in range(arr.size)]
        elif v is not None and not isinstance(v, str | bytes):
            out += leaves(v, path + ".", skip_meta)
    return out


def _resolve(msg: Any, path: str) -> Any:
    """What sits at ``path``; BagError naming the step and what that level has."""
    v = msg
    for step in path.split("."):
        m = _STEP.match(step)
        if m is None or not hasattr(v, m.group(1)):
            have = ", ".join(_fields_of(v)) or "no fields"
            raise BagError(f"field path {path!r}: no field {step!r} here; this level has: {have}")
        v = getattr(v, m.group(1))
        if m.group(2) is not None:
            i, n = int(m.group(2)), len(v)
            if i >= n:
                raise BagError(f"field path {path!r}: index {i} outside the {n} values of {m.group(1)}")
            v = v[i]
    return v


def value_at(msg: Any, path: str) -> float:
    """The number at ``path``; BagError naming the path and what the message has there."""
    v = _resolve(msg, path)
    if not _is_number(v):
        raise BagError(
            f"field path {path!r} is not a number but a {type(v).__name__}; under it: {expand(msg, (path,))}"
        )
    return float(v)


def expand(msg: Any, paths: tuple[str, ...]) -> list[str]:
    """Field paths to numeric leaves: each path as given if it names a number, else every leaf
    under it (a sub-message or an array); no paths: every leaf of the message."""
    if not paths:
        return leaves(msg)
    out: list[str] = []
    for p in paths:
        v = _resolve(msg, p)
        if _is_number(v):
            out.append(p)
        elif isinstance(v, list | tuple | np.ndarray):
            out += [f"{p}[{i}]" for i in range(len(v))]
        else:
            found = leaves(v, p + ".", skip_meta=False)
            if not found:
                raise BagError(f"field path {p!r} names a {type(v).__name__} without numbers")
            out += found
    return out


class FieldReader:
    """The numbers at a topic's leaf paths (from :func:`expand`), read from each message by
    ``operator.attrgetter`` (whole arrays as they are), and a chunk of rows as one array."""

    def __init__(self, paths: list[str]) -> None:
        import operator

        self.paths = paths
        parsed = [_LEAF.match(p).groups() for p in paths]  # type: ignore[union-attr]
        simple = all("[" not in base and all(_NAME.match(s) for s in base.split(".")) for base, _ in parsed)
        self.bases = list(dict.fromkeys(base for base, _ in parsed))
        self.index = [(self.bases.index(base), None if i is None else int(i)) for base, i in parsed]
        self.whole = simple and len(self.bases) == 1 and self.index == [(0, k) for k in range(len(paths))]
        self.scalars = simple and all(i is None for _, i in self.index)
        get = operator.attrgetter(*self.bases) if simple else None
        if self.whole or (self.scalars and len(self.bases) > 1):
            self.read: Callable[[Any], Any] = get  # type: ignore[assignment]
        elif self.scalars:
            self.read = lambda msg: (get(msg),)  # type: ignore[misc]
        elif simple:
            one = len(self.bases) == 1
            idx = self.index

            def read(msg: Any) -> list[Any]:
                vals = (get(msg),) if one else get(msg)  # type: ignore[misc]
                return [vals[b] if i is None else vals[b][i] for b, i in idx]

            self.read = read
        else:
            self.read = lambda msg: [_resolve(msg, p) for p in paths]

    def __call__(self, msg: Any) -> Any:
        try:
            return self.read(msg)
        except (IndexError, AttributeError):
            return [value_at(msg, p) for p in self.paths]  # the error naming the path

    def array(self, rows: list[Any]) -> np.ndarray:
        """``(len(rows), len(paths))`` floats; BagError naming the path when an array of a later
        message is shorter than the first message's."""
        k = len(self.paths)
        if self.whole:
            lens = np.fromiter(map(len, rows), dtype=np.int64, count=len(rows))
            if (lens < k).any():
                i = int(np.argmax(lens < k))
                raise BagError(
                    f"field path {self.paths[-1]!r}: index {k - 1} outside the {int(lens[i])} values of "
                    f"{self.bases[0].rpartition('.')[2]}"
                )
            if (lens > k).any():
                rows = [r[:k] for r in rows]
        try:
            return np.array(rows, dtype=float).reshape(len(rows), k)
        except (TypeError, ValueError):
            for r in rows:  # the first value that is not a number, by its path
                for p, v in zip(self.paths, r, strict=True):
                    if not _is_number(v):
                        raise BagError(f"field path {p!r} is not a number but a {type(v).__name__}") from None
            raise
