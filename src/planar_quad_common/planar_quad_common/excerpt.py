"""Short excerpts of bad input for error messages: a refusal quotes what it refuses, never a
megabyte of it (a YAML alias bomb expands to gigabytes when printed whole). No rclpy."""

from __future__ import annotations

import reprlib
from typing import Any

#: The longest excerpt a message quotes, in characters.
EXCERPT_CHARS = 80

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother = 3, EXCERPT_CHARS, EXCERPT_CHARS
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 8


def excerpt(value: Any, limit: int = EXCERPT_CHARS) -> str:
    """``repr(value)`` cut to at most ``limit`` characters (nesting and lengths cut first, so a
    huge or deeply nested value costs no more than its excerpt), with the full length said when
    a string was cut."""
    if isinstance(value, str) and len(value) > limit:
        return repr(value[: max(limit - 2, 1)]) + f"... ({len(value)} characters)"
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[: max(limit - 3, 0)] + "..."
