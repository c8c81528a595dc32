"""The project's one JSON encoder for reports: records with their own JSON form (a
``to_json()`` method), dataclasses, numpy values, non-finite floats.

Reports are strict JSON (any reader parses them): NaN is written as ``null``, infinities as
the strings ``"inf"`` / ``"-inf"``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def to_jsonable(v: Any) -> Any:
    """``v`` as plain JSON values (dicts with string keys, lists, numbers, strings, None)."""
    if callable(getattr(v, "to_json", None)) and not isinstance(v, type):
        return to_jsonable(v.to_json())
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: to_jsonable(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, dict):
        return {str(k): to_jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple | set):
        return [to_jsonable(x) for x in (sorted(v) if isinstance(v, set) else v)]
    if isinstance(v, np.ndarray):
        return to_jsonable(v.tolist())
    if isinstance(v, np.generic):
        return to_jsonable(v.item())
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def write_json(path: str | Path, v: Any) -> None:
    """Write ``v`` (see :func:`to_jsonable`) as indented strict JSON."""
    Path(path).write_text(json.dumps(to_jsonable(v), indent=1, allow_nan=False))
