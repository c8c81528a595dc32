"""A matched policy through the graph: the plant's own PPO policy drives it, equal to the
in-process reference, and the summary's structure is that policy's loop."""

import numpy as np
import pytest

from planar_quad_eval import ci3, ci3_summary

pytestmark = pytest.mark.graph


def test_heavy_payload_runs_its_own_policy_through_the_graph_equal_to_the_reference(tmp_path):
    kw = dict(
        scenarios=["heavy_payload"],
        noise_levels=[0.0, 0.2],
        seeds=[0],
        rollouts=4,
        horizon=20,
        modes=["injection"],
        betas=["retention"],
        jobs=2,
    )
    nominal = ci3.CI3Plan(**kw)
    matched = ci3.CI3Plan(**kw, policy_set="matched")
    rows = ci3.execute(matched, tmp_path / "m")
    assert len(rows) == 4 and all(r["ok"] for r in rows)
    assert all(r["max_abs_diff_vs_reference"] == 0 for r in rows)
    assert all(r["name"].endswith("_matched") and "reused_from" not in r for r in rows)
    c3 = ci3_summary.summarise(matched, rows, n_boot=50)
    s = c3["structure"]["HP"]
    assert s["policy_file"].endswith("heavy_payload_ppo/policy.pt")
    own = np.asarray(s["a_cl"])
    other = np.asarray(ci3_summary.structure(nominal)["HP"]["a_cl"])
    assert not np.allclose(own, other)  # a different controller, a different loop
    zero = [r for r in c3["rows"] if r["noise_level"] == 0]
    assert zero and all(r["action_var_reduction_pct"] == 0 and r["cov_reduction_pct"] == 0 for r in zero)


def test_plants_whose_matched_policy_is_the_nominal_one_reuse_the_nominal_run(tmp_path):
    kw = dict(scenarios=["payload_mismatch"], noise_levels=[0.2], seeds=[0], rollouts=2, horizon=10)
    kw |= dict(modes=["injection"], betas=["stated"], jobs=2)
    nominal_rows = ci3.execute(ci3.CI3Plan(**kw), tmp_path / "n")
    rows = ci3.execute(ci3.CI3Plan(**kw, policy_set="matched"), tmp_path / "m", nominal_rows=nominal_rows)
    assert [r["reused_from"] for r in rows] == [r["name"] for r in nominal_rows]
    assert [r["bag"] for r in rows] == [r["bag"] for r in nominal_rows]
    assert not (tmp_path / "m").exists()  # nothing ran again
