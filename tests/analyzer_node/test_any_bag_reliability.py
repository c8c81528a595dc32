"""Foreign bags that break the analysis's assumptions (docs/RELIABILITY.md, round 3, item 10):
each is an error for its bag that says where, never a traceback and never a number computed
silently, and the good bag beside it keeps its report."""

import json

import numpy as np
import pytest
from test_any_bag import plant, write_mcap

from analyzer_node.report import main as analyze


def _analyze(tmp_path, bags, *extra, state="/joint_states:position"):
    out = tmp_path / "report"
    rc = analyze(
        [
            *map(str, bags),
            "--out",
            str(out),
            "--state",
            state,
            "--command",
            "/cmd_vel:linear.x,angular.z",
            "--bootstrap",
            "50",
            *extra,
        ]
    )
    return rc, json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else None


@pytest.fixture(scope="module")
def episodes():
    return plant(seed=3)[:6]


def test_a_nan_state_is_an_error_naming_where_and_the_good_bag_keeps_its_report(tmp_path, episodes, capsys):
    good, bad = tmp_path / "good.mcap", tmp_path / "nan.mcap"
    write_mcap(good, episodes)
    write_mcap(bad, episodes, nan_at=(2, 5))
    rc, rep = _analyze(tmp_path, [bad, good])
    assert rc == 1 and rep is not None
    err = rep["bags"][0]["error"]
    assert "non-finite values, the first at message 127" in err and "field position[0] = nan" in err, err
    assert rep["bags"][1]["episodes"] == 6 and "error" not in rep["bags"][1]
    assert np.isfinite(rep["bags"][1]["metrics"]["trace_sigma_x"]["mean"])
    assert "Traceback" not in capsys.readouterr().err


def test_a_clock_reset_between_episodes_is_an_error_not_a_silent_fit(tmp_path, episodes):
    """Tried: rc 0 with 2 of 4 episodes and a fitted A of R^2 0.09 (true A recovered elsewhere)."""
    bag = tmp_path / "reset.mcap"
    write_mcap(bag, episodes[:4], reset_after=1)
    rc, rep = _analyze(tmp_path, [bag])
    assert rc == 1
    err = rep["bags"][0]["error"]
    assert "time goes backwards on /joint_states (state) at message 122" in err, err
    assert "a clock reset between episodes?" in err


def test_one_topic_with_two_types_is_an_error_naming_both(tmp_path, episodes, capsys):
    """A bag of two MCAP files whose /cmd_vel changed type between them."""
    bag = tmp_path / "two_types"
    bag.mkdir()
    write_mcap(bag / "a.mcap", episodes[:3])
    write_mcap(bag / "b.mcap", episodes[3:], t0=10**12, cmd_type="joint_state")
    rc, rep = _analyze(tmp_path, [bag])
    err = rep["bags"][0]["error"]
    assert rc == 1 and "holds two message types" in err and "JointState" in err and "Twist" in err, err
    assert "Traceback" not in capsys.readouterr().err


def test_an_empty_array_field_is_an_error(tmp_path, episodes, capsys):
    bag = tmp_path / "empty.mcap"
    write_mcap(bag, episodes)
    rc, rep = _analyze(tmp_path, [bag], state="/joint_states:velocity")
    err = rep["bags"][0]["error"]
    assert rc == 1 and "hold no number in its first message (an empty array?)" in err, err
    assert "Traceback" not in capsys.readouterr().err


def test_bootstrap_0_is_refused_by_name(tmp_path, episodes, capsys):
    bag = tmp_path / "good.mcap"
    write_mcap(bag, episodes)
    with pytest.raises(SystemExit) as exit_:
        _analyze(tmp_path, [bag], "--bootstrap", "0")
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "--bootstrap: '0': expected a number of bootstrap resamples >= 1" in err
