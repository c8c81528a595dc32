"""Scenario table and seeding convention."""

import numpy as np
import pytest

from planar_quad_common.seeding import STREAM_INITIAL_STATE, STREAM_NOISE, episode_rng
from quad_sim.scenarios import SCENARIO_KEYS, SCENARIOS, get_scenario


def test_table_has_the_four_ci3_scenarios():
    assert SCENARIO_KEYS == ("nominal_hover", "heavy_payload", "agile_pitch", "payload_mismatch")
    assert [s.abbrev for s in SCENARIOS.values()] == ["NH", "HP", "AP", "PM"]
    assert [s.matched for s in SCENARIOS.values()] == [True, True, True, False]
    for s in SCENARIOS.values():
        assert s.rationale and s.dt > 0 and len(s.init_half_width) == 6


def test_lookup_by_key_or_abbreviation_and_clear_error():
    assert get_scenario("PM").key == "payload_mismatch"
    assert get_scenario(" Nominal_Hover ").key == "nominal_hover"
    with pytest.raises(ValueError, match=r"unknown scenario 'hover'.*nominal_hover \(NH\)"):
        get_scenario("hover")


def test_initial_states_are_seeded_per_seed_and_episode():
    s = get_scenario("NH")
    a = s.initial_state(0, 3)
    assert np.array_equal(a, s.initial_state(0, 3))
    assert not np.array_equal(a, s.initial_state(0, 4))
    assert not np.array_equal(a, s.initial_state(1, 3))
    xs = np.array([s.initial_state(0, e) for e in range(200)])
    assert np.all(np.abs(xs) <= np.asarray(s.init_half_width))
    assert np.all(xs.max(axis=0) > 0.8 * np.asarray(s.init_half_width))


def test_streams_are_independent_and_validated():
    a = episode_rng(5, 2, STREAM_INITIAL_STATE).normal(size=4)
    b = episode_rng(5, 2, STREAM_NOISE).normal(size=4)
    assert not np.allclose(a, b)
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="non-negative integer"):
            episode_rng(bad, 0, 0)


def test_documented_scenario_table_matches_the_code():
    from pathlib import Path

    from quad_sim.scenarios import scenario_table_markdown

    readme = (Path(__file__).resolve().parents[2] / "docs" / "model.md").read_text()
    for line in scenario_table_markdown().splitlines()[2:]:
        without_rationale = line.rsplit("|", 2)[0] + "|"
        assert without_rationale in readme, without_rationale
