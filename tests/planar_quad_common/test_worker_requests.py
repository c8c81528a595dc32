"""A graph worker's request reader against bad requests (docs/RELIABILITY.md, round 3, item 9):
refused by name, the next request served, end of input ends the process."""

import json
import os

import pytest
from conftest import end_session, session_process

from planar_quad_eval.graph.launcher import domain_lease, ros2_executable

pytestmark = pytest.mark.graph


def test_bad_request_lines_and_unrunnable_runs_are_answered_and_end_of_input_ends_the_worker(tmp_path):
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("suppressor:\n  ros__parameters:\n    beta: [unclosed\n")
    lines = [
        "[1, 2]",
        "null",
        "5",
        '{"op": "fly"}',
        json.dumps({"op": "run", "id": 1, "args": ["--ros-args", "--params-file", "/nonexistent.yaml"]}),
        json.dumps({"op": "run", "id": 2, "args": ["--ros-args", "--params-file", str(tmp_path)]}),
        json.dumps({"op": "run", "id": 3, "args": [], "log": "/proc/planar_quad_nope/x.log"}),
        json.dumps(
            {
                "op": "run",
                "id": 4,
                "args": ["--ros-args", "--params-file", str(bad_yaml)],
                "log": str(tmp_path / "run4.log"),
            }
        ),
    ]
    with domain_lease() as domain:
        env = dict(
            os.environ,
            PLANAR_QUAD_WORKER="1",
            ROS_DOMAIN_ID=str(domain),
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        )
        proc = session_process([ros2_executable(), "run", "suppressor_node", "suppressor"], env, stdin=True)
        try:
            proc.stdin.write("\n".join(lines) + "\n")
            proc.stdin.flush()
            answers = []  # (runs queued when the input ends are not served: read them first)
            while sum(a["event"] == "quiet" for a in answers) < 4:
                line = proc.stdout.readline()
                assert line, proc.stderr.read()[-3000:]
                answers.append(json.loads(line))
            out, err = proc.communicate("", timeout=60)  # stdin closes: the worker must end
        finally:
            end_session(proc)
    assert proc.returncode == 0, err[-3000:]  # it ended by itself once its input ended
    assert out == ""
    done = {a["id"]: a for a in answers if a["event"] == "done"}
    assert [a["id"] for a in answers if a["event"] == "quiet"] == [1, 2, 3, 4]
    assert all(done[i]["exit_code"] == 2 for i in (1, 2, 3, 4))
    assert "'/nonexistent.yaml' is not found: expected a YAML parameter file" in done[1]["error"]
    assert "is a directory" in done[2]["error"]
    assert "cannot be written: No such file or directory" in done[3]["error"]
    assert "Couldn't parse params file" in (tmp_path / "run4.log").read_text()
    for refused in ("'[1, 2]'", "'null'", "'5'"):
        assert f"refused request {refused}: expected a JSON object with an 'op'" in err
    assert "refused request with op 'fly'" in err and "Traceback" not in err
