"""Foreign bags that break the analysis's assumptions (docs/RELIABILITY.md, round 3, item 10):
each is an error for its bag that says where, never a traceback and never a number computed
silently, and the good bag beside it keeps its report."""

import json

import numpy as np
import pytest
from test_any_bag import plant, write_mcap

from analyzer_node.analyze_cli import main as analyze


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


def _raw_mcap(path, schema: bytes | None, encoding: str = "cdr", payload: int = 60, profile: str = "ros2"):
    """/joint_states with the given schema (None: schema id 0, no definition) and a good /cmd_vel."""
    from mcap.writer import Writer
    from test_any_bag import TWIST

    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile=profile)
        sid = 0
        if schema is not None:
            sid = w.register_schema(
                name="sensor_msgs/msg/JointState",
                encoding="jsonschema" if encoding == "json" else "ros2msg",
                data=schema,
            )
        cid = w.register_channel(topic="/joint_states", message_encoding=encoding, schema_id=sid)
        sid2 = w.register_schema(name="geometry_msgs/msg/Twist", encoding="ros2msg", data=TWIST.encode())
        cid2 = w.register_channel(topic="/cmd_vel", message_encoding="cdr", schema_id=sid2)
        for k in range(50):
            w.add_message(
                channel_id=cid, log_time=k * 10**7, publish_time=k * 10**7, data=b"\0\1\0\0" + bytes(payload)
            )
            w.add_message(
                channel_id=cid2,
                log_time=k * 10**7 + 5,
                publish_time=k * 10**7 + 5,
                data=b"\0\1\0\0" + bytes(48),
            )
        w.finish()
    return path


@pytest.mark.parametrize(
    ("case", "expected"),
    [  # issue 32 item 15: each was a traceback, and a damaged file cost its folder's good files
        ("empty", "is empty (0 bytes): not an MCAP file"),
        ("json", "channel /joint_states is json-encoded with a jsonschema schema; expected CDR"),
        ("no_definition", "channel /joint_states is cdr-encoded with no schema"),
        (
            "no_definition_ros2",
            "channel /joint_states (sensor_msgs/msg/JointState) stores no message definition",
        ),
        ("unparsable_schema", "does not decode by its schema (sensor_msgs/msg/JointState)"),
        (
            "unparsable_schema_other_profile",
            "cannot be decoded by its channel's schema (or the schema does not parse)",
        ),
        ("mismatched_schema", "does not decode by its schema (sensor_msgs/msg/JointState)"),
    ],
)
def test_a_bag_that_cannot_be_decoded_is_its_own_named_error(tmp_path, episodes, capsys, case, expected):
    good = tmp_path / "good.mcap"
    write_mcap(good, episodes)
    bad = tmp_path / f"{case}.mcap"
    if case == "empty":
        bad.write_bytes(b"")
    elif case == "json":
        _raw_mcap(bad, b"{}", encoding="json", profile="")
    elif case == "no_definition":
        _raw_mcap(bad, None, profile="")
    elif case == "no_definition_ros2":
        _raw_mcap(bad, b"", profile="ros2")
    elif case == "unparsable_schema":
        _raw_mcap(bad, b"this is not ::: a message definition {{")
    elif case == "unparsable_schema_other_profile":
        _raw_mcap(bad, b"this is not ::: a message definition {{", profile="")
    else:  # a definition whose fields need more bytes than each message has
        _raw_mcap(bad, b"float64[] position\nfloat64[100] b\n", payload=8)
    rc, rep = _analyze(tmp_path, [bad, good])
    err = rep["bags"][0]["error"]
    assert rc == 1 and expected in err and str(bad) in err, err
    assert rep["bags"][1]["episodes"] == 6 and "error" not in rep["bags"][1]
    assert "Traceback" not in capsys.readouterr().err


def test_a_file_cut_short_is_read_up_to_the_damage_and_its_folders_good_files_kept(
    tmp_path, episodes, capsys
):
    one = tmp_path / "cut.mcap"
    write_mcap(one, episodes, chunk_size=2048)  # small chunks, as a recorder writes them
    one.write_bytes(one.read_bytes()[: one.stat().st_size * 2 // 3])
    folder = tmp_path / "folder"
    folder.mkdir()
    write_mcap(folder / "a.mcap", episodes[:3])
    write_mcap(folder / "b.mcap", episodes[3:], t0=10**12)
    (folder / "b.mcap").write_bytes((folder / "b.mcap").read_bytes()[:5000])  # inside its one chunk
    (folder / "c.mcap").write_bytes(b"")
    rc, rep = _analyze(tmp_path, [one, folder])
    cut, fold = rep["bags"]
    assert rc == 1 and cut["recovered"] and 0 < cut["episodes"] < 6, cut.get("error")
    assert (
        "has no readable summary (cut short or damaged); read up to the damage: cut.mcap: stream ends early"
        in cut["error"]
    )
    assert fold["episodes"] == 3 and "b.mcap" in fold["error"] and "c.mcap' is empty" in fold["error"]
    assert np.isfinite(fold["metrics"]["trace_sigma_x"]["mean"])
    assert "Traceback" not in capsys.readouterr().err
