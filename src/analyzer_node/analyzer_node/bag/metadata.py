"""A bag's metadata.yaml and the run configuration stored in it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml

from analyzer_node.bag.errors import BagError

#: Key of the run configuration (JSON) in the bag's metadata custom_data.
CONFIG_KEY = "planar_quad.config"


def read_metadata(bag: str | Path) -> dict:
    """The ``rosbag2_bagfile_information`` mapping of a bag directory's metadata.yaml."""
    path = Path(bag) / "metadata.yaml"
    if not path.exists():
        raise BagError(f"{str(Path(bag))!r} is not a rosbag2 directory: metadata.yaml is missing")
    try:
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when present: ~10x faster
        return yaml.load(path.read_text(), Loader=loader)["rosbag2_bagfile_information"]
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{str(path)!r} is not valid rosbag2 metadata: {exc}") from exc


def read_config(bag: str | Path) -> dict[str, Any]:
    """The run configuration stored in a bag's metadata custom_data (empty when absent);
    BagError when it is not a JSON object."""
    raw = (read_metadata(bag).get("custom_data") or {}).get(CONFIG_KEY)
    if not raw:
        return {}
    try:
        config = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise BagError(f"{str(bag)!r}: the run configuration ({CONFIG_KEY}) is not JSON: {exc}") from exc
    if not isinstance(config, dict):
        raise BagError(f"{str(bag)!r}: the run configuration ({CONFIG_KEY}) is not a JSON object: {raw[:80]}")
    return config
