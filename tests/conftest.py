"""Shared fixtures: a graph of node processes in its own ROS domain, stopped in teardown."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from analyzer_node.launcher import Graph, domain_lease

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # also for anything started in-process


@pytest.fixture
def graph(tmp_path) -> Iterator[Graph]:
    """A :class:`Graph` with a leased ROS_DOMAIN_ID; every process it started is stopped after the test."""
    with domain_lease() as domain, Graph(domain, tmp_path / "logs") as g:
        yield g
