"""A matched policy through the graph: the plant's own PPO policy drives it, equal to the
in-process reference, and the summary's structure is that policy's loop."""

import numpy as np
import pytest
from local_runs import execute_locally

from planar_quad_eval.protocols.ci3 import summary as ci3_summary
from planar_quad_eval.protocols.ci3.cli import nominal_twin
from planar_quad_eval.protocols.ci3.plan import CI3Plan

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
    nominal = CI3Plan(**kw)
    matched = CI3Plan(**kw, policy_set="matched")
    rows = execute_locally(matched, tmp_path / "m")
    assert len(rows) == 4 and all(r.ok for r in rows)
    assert all(r.max_abs_diff_vs_reference == 0 for r in rows)
    assert all(r.name.endswith("_matched") and r.reused_from is None for r in rows)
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
    nominal_rows = execute_locally(CI3Plan(**kw), tmp_path / "n")
    rows = execute_locally(
        CI3Plan(**kw, policy_set="matched"), tmp_path / "m", reuse=nominal_twin(nominal_rows)
    )
    assert [r.reused_from for r in rows] == [r.name for r in nominal_rows]
    assert [r.bag for r in rows] == [r.bag for r in nominal_rows]
    assert not (tmp_path / "m").exists()  # nothing ran again
