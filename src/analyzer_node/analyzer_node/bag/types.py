"""Message types of a bag: Kilted's standard store plus the project's ``.msg`` definitions."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

BASE_STORE = Stores.ROS2_KILTED


def load_msgdefs(msg_dirs: Iterable[Path], package: str) -> dict[str, str]:
    """``{'pkg/msg/Name': text}`` for every ``Name.msg`` in the given directories."""
    defs: dict[str, str] = {}
    for d in msg_dirs:
        for f in sorted(Path(d).glob("*.msg")):
            defs[f"{package}/msg/{f.stem}"] = f.read_text()
    return defs


def make_typestore(msgdefs: dict[str, str] | None = None) -> Any:
    """Kilted's standard types plus the given ``.msg`` definitions."""
    store = get_typestore(BASE_STORE)
    types: dict = {}
    for name, text in (msgdefs or {}).items():
        types.update(get_types_from_msg(text, name))
    if types:
        store.register(types)
    return store
