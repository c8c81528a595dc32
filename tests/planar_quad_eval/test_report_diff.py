"""report_diff: every shared number compared exactly; run-to-run keys left out."""

import json

import numpy as np

from planar_quad_eval.report_diff import diff, main


def test_numbers_are_compared_exactly_and_volatile_keys_ignored(tmp_path):
    a = {"wall_s": 1.0, "ci1": {"corr": 0.96, "ci": [0.9, None]}, "x": 1}
    b = {"wall_s": 9.0, "ci1": {"corr": 0.96, "ci": [0.9, float("nan")]}, "x": 1.0, "new": 2}
    differ, only = diff(a, b, {"wall_s"})
    assert differ == [] and only == ["only in the second: new"]
    b["ci1"]["corr"] = float(np.nextafter(0.96, 1.0))  # one bit off
    differ, _ = diff(a, b, {"wall_s"})
    assert differ == [f"ci1.corr: 0.96 != {float(np.nextafter(0.96, 1.0))!r}"]
    (tmp_path / "a.json").write_text(json.dumps(a))
    (tmp_path / "b.json").write_text(json.dumps(b))
    assert main([str(tmp_path / "a.json"), str(tmp_path / "a.json")]) == 0
    assert main([str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 1
    assert main([str(tmp_path / "a.json"), str(tmp_path / "missing.json")]) == 2


def test_a_relative_tolerance_accepts_a_change_of_rounding_and_says_the_largest(tmp_path, capsys):
    a = {"m": [1.0, 2.0, 0.0], "s": "x"}
    b = {"m": [1.0 + 4e-16, 2.0, 0.0], "s": "x"}
    assert diff(a, b, set(), rel_tol=1e-15) == ([], [])
    assert diff(a, b, set())[0] == ["m[0]: 1.0 != 1.0000000000000004"]
    assert diff(a, {"m": [1.1, 2.0, 0.0], "s": "x"}, set(), rel_tol=1e-15)[0] == ["m[0]: 1.0 != 1.1"]
    (tmp_path / "a.json").write_text(json.dumps(a))
    (tmp_path / "b.json").write_text(json.dumps(b))
    assert main([str(tmp_path / "a.json"), str(tmp_path / "b.json"), "--rel-tol", "1e-15"]) == 0
    out = capsys.readouterr().out
    assert "0 differ beyond a relative 1e-15" in out and "largest relative difference 4.44e-16 at m[0]" in out
