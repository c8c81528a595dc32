"""The deployment condition: the one mapping from a named filter to the suppressor's parameters
and to its linear form, both through the suppressor's own configuration."""

from __future__ import annotations

import json

import numpy as np
import pytest

from suppressor_node.chain import parse_chain
from suppressor_node.conditions import DeploymentCondition
from suppressor_node.core import SuppressorConfig, config_from_params
from suppressor_node.filters import Smoother, StateSpace, smoother_cutoff_hz

DT = 0.02


def _same(a: StateSpace, b: StateSpace) -> bool:
    return all(np.array_equal(x, y) for x, y in zip((a.a, a.b, a.c, a.d), (b.a, b.b, b.c, b.d), strict=True))


@pytest.mark.parametrize(
    "cond",
    [
        DeploymentCondition.unfiltered(),
        DeploymentCondition.smoother(0.3),
        DeploymentCondition.lowpass("butterworth", 2.868910),
        DeploymentCondition.lowpass("critical", 1.5),
    ],
    ids=lambda c: c.name,
)
def test_the_parameters_give_the_suppressor_the_filter_whose_state_space_the_condition_gives(cond):
    params = {"mode": "command", **cond.suppressor_params()}
    node_config = config_from_params(params)  # what the suppressor node builds from them
    assert node_config.make_chain().describe() == cond.filter_chain(2, DT).describe()
    assert _same(node_config.make_chain().state_space(), cond.state_space(2, DT))


def test_each_family_has_the_linear_form_of_its_filter():
    assert DeploymentCondition.unfiltered().state_space(2, DT).a.shape == (0, 0)  # y = x, no state
    assert _same(DeploymentCondition.unfiltered().state_space(2, DT), StateSpace.identity(2))
    assert _same(DeploymentCondition.smoother(0.3).state_space(2, DT), Smoother("s", 0.3).state_space(2))
    bw = DeploymentCondition.lowpass("butterworth", 3.0)
    assert _same(bw.state_space(2, DT), parse_chain(bw.stages(), 2, DT).state_space())
    assert bw.stages() == [{"type": "lowpass", "cutoff_hz": 3.0, "kind": "butterworth"}]
    assert json.loads(bw.suppressor_params()["filter_chain"]) == bw.stages()


def test_the_cutoff_lives_with_the_filter():
    assert DeploymentCondition.lowpass("butterworth", 2.5).cutoff_hz(DT) == 2.5
    assert (
        DeploymentCondition.smoother(0.3).cutoff_hz(DT)
        == smoother_cutoff_hz(0.3, DT)
        == Smoother("s", 0.3).cutoff_hz(DT)
    )
    assert DeploymentCondition.smoother(0.85).cutoff_hz(DT) is None  # it never falls to -3 dB
    assert (
        DeploymentCondition.unfiltered().cutoff_hz(DT) is None
        and not DeploymentCondition.unfiltered().filtered
    )


def test_a_bad_condition_is_refused_by_the_suppressors_own_checks():
    with pytest.raises(ValueError, match="beta"):
        DeploymentCondition.smoother(1.5).config(2, DT)
    with pytest.raises(ValueError, match="cutoff_hz"):
        DeploymentCondition.lowpass("butterworth", 40.0).config(2, DT)  # above Nyquist at 50 Hz
    assert SuppressorConfig(beta=1.0).make_chain().state_space().a.shape == (0, 0)
