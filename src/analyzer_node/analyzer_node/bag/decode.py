"""Messages of a foreign bag decoded by the definitions it stores (rosbags' type stores), with
every way that can fail a :class:`BagError` naming the file, the channel and why: a channel
without a definition, a definition that does not parse, bytes that do not fit it."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from analyzer_node.bag.errors import BagError
from planar_quad_common.excerpt import excerpt


def decoded(
    deserialize: Callable[[bytes, str], Any], raw: bytes, kind: str, topic: str, f: Path, t: int
) -> Any:
    """One message decoded by its schema; BagError naming where when the bytes do not fit it."""
    try:
        return deserialize(raw, kind)
    except Exception as exc:  # a schema that does not match the bytes: IndexError, struct.error, ...
        raise BagError(
            f"{str(f)!r}: the message on {topic} at t = {int(t)} ns does not decode by its schema "
            f"({kind}): {type(exc).__name__}: {excerpt(str(exc), 200)}"
        ) from None


def store_of(f: Path, topic: str, kind: str, msgdef: str) -> Any:
    """A type store of one channel's ros2msg (else ros2idl) definition; BagError when it has none
    or it does not parse."""
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    if not kind or not msgdef.strip():
        raise BagError(
            f"{str(f)!r}: channel {topic} ({kind or 'no type'}) stores no message definition; expected a "
            "ros2msg or ros2idl schema to decode it by"
        )
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(get_types_from_msg(msgdef, kind))
    except Exception:
        try:
            store.register(get_types_from_idl(msgdef))
        except Exception as exc:
            raise BagError(
                f"{str(f)!r}: channel {topic} ({kind}) has a message definition that does not parse: "
                f"{type(exc).__name__}: {excerpt(str(exc), 200)}"
            ) from None
    return store


def typestore(f: Path, conns: list[Any]) -> Any:
    """A rosbags type store of the message definitions an MCAP file stores for ``conns``;
    BagError naming a channel that stores none."""
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    typs: dict[str, Any] = {}
    for c in conns:
        if not str(c.msgdef.data).strip():
            raise BagError(
                f"{str(f)!r}: channel {c.topic} ({c.msgtype}) stores no message definition (an empty "
                "schema); expected a ros2msg or ros2idl schema to decode it by"
            )
        if c.msgdef.format in (MessageDefinitionFormat.MSG, MessageDefinitionFormat.IDL):
            try:
                typs.update(types_of(c, get_types_from_msg, get_types_from_idl))
            except Exception as exc:  # rosbags' parsers raise their own types
                raise BagError(
                    f"{str(f)!r}: channel {c.topic} ({c.msgtype}) has a message definition that does not "
                    f"parse: {type(exc).__name__}: {excerpt(str(exc), 200)}"
                ) from None
        else:
            raise BagError(
                f"{str(f)!r}: channel {c.topic} ({c.msgtype}) stores no message definition; expected a "
                "ros2msg or ros2idl schema to decode it by"
            )
    store = get_typestore(Stores.EMPTY)
    store.register(typs)
    return store


def types_of(c: Any, from_msg: Callable[..., Any], from_idl: Callable[..., Any]) -> dict[str, Any]:
    from rosbags.interfaces import MessageDefinitionFormat

    if c.msgdef.format == MessageDefinitionFormat.MSG:
        return dict(from_msg(c.msgdef.data, c.msgtype))
    typs: dict[str, Any] = {}
    sep = "=" * 80 + "\n"
    data = c.msgdef.data
    for part in data.split(sep)[1:] if data.startswith(f"{sep}IDL: ") else [data]:
        typs.update(from_idl(part.split("\n", 1)[1] if part.startswith("IDL: ") else part))
    return typs
