"""field_eval's statistics and answers on a table made by hand (no graph): the Student-t CI over
training seeds, the paired changes, the 5 % return floor and the smoothest combinations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from planar_quad_eval.protocols.field.plan import FieldPlan, FieldPolicy
from planar_quad_eval.protocols.field.summary import answers, cells, reproduction, t_interval
from planar_quad_eval.protocols.gym.plan import GymPlan


def _plan() -> FieldPlan:
    policies = [FieldPolicy(m, s, "") for m in ("ppo", "ppo_caps") for s in (0, 1, 2)]
    settings = GymPlan("Pendulum-v1", "", betas=(0.5,), noises=("none",), dt=0.05, low=(-2.0,), high=(2.0,))
    return FieldPlan(policies, settings)


def _table():
    """Return and Sm per (method, seed, condition): ppo_caps smoother than ppo undeployed; the
    smoother at 0.5 lowers Sm and costs 2 % of return, the Butterworth costs 20 %."""
    sm = {("ppo", "none"): 0.40, ("ppo", "smoother_0.5"): 0.30, ("ppo", "butterworth"): 0.10,
          ("ppo", "rate_limit"): 0.39, ("ppo_caps", "none"): 0.35, ("ppo_caps", "smoother_0.5"): 0.25,
          ("ppo_caps", "butterworth"): 0.09, ("ppo_caps", "rate_limit"): 0.34}  # fmt: skip
    ret = {"none": -200.0, "smoother_0.5": -204.0, "butterworth": -240.0, "rate_limit": -201.0}
    table = {}
    for (m, c), v in sm.items():
        for s in (0, 1, 2):
            eps = [{"return": ret[c] - s, "smoothness": v + 0.01 * s + 0.001 * k, "mean_abs_du": 0.1,
                    "clipped_fraction": 0.0} for k in range(2)]  # fmt: skip
            table[(m, s, c, "none")] = eps
    return table


def test_the_seed_interval_is_students_t():
    v = [1.0, 2.0, 4.0, 7.0]
    st = t_interval(v)
    lo, hi = stats.t.interval(0.95, 3, loc=np.mean(v), scale=stats.sem(v))
    assert st["mean"] == 3.5 and st["ci"] == pytest.approx([lo, hi]) and st["n"] == 4
    assert t_interval([2.0])["ci"] == [2.0, 2.0] and t_interval([])["n"] == 0


def test_cells_pair_by_seed_against_the_base_and_the_undeployed_policy():
    out = cells(_plan(), _table())["none"]
    caps = out["none"]["ppo_caps"]
    assert caps["smoothness"]["per_seed"] == pytest.approx({0: 0.3505, 1: 0.3605, 2: 0.3705})
    assert caps["vs_base_smoothness_pct"]["mean"] == pytest.approx(100 * -0.05 / 0.4105)
    assert caps["vs_base_smoothness_pct"]["ci"] == pytest.approx([100 * -0.05 / 0.4105] * 2)  # no spread
    sm = out["smoother_0.5"]["ppo"]
    assert sm["vs_none_return_pct"]["mean"] == pytest.approx(100 * -4.0 / 201.0)
    assert (
        "vs_base_smoothness_pct" not in out["none"]["ppo"]
        and "vs_none_smoothness_pct" not in out["none"]["ppo"]
    )


def test_answers_keep_to_the_return_floor():
    a = answers(_plan(), _table(), "none")
    assert a["base_return"] == -201.0 and a["return_floor"] == pytest.approx(-201.0 - 0.05 * 201.0)
    assert a["best_training_method"]["method"] == "ppo_caps"
    assert (
        a["suppressor_on_base"]["condition"] == "smoother_0.5"
    )  # the Butterworth is smoother but costs 20 %
    assert (a["best_deployed"]["method"], a["best_deployed"]["condition"]) == ("ppo_caps", "smoother_0.5")
    assert a["best_published"] == {"smoothness": 0.29, "source": "PAVE, SAC", "reached": True}
    assert a["composition"]["ppo_caps"]["condition"] == "smoother_0.5"


def test_reproduction_sets_the_published_row_beside_ours():
    rows = {r["method"]: r for r in reproduction(_plan(), _table())}
    ret = rows["ppo"]["return"]
    assert ret["published"] == [-169.4, 93.4] and ret["episodes"] == 6
    assert ret["difference_in_published_std"] == pytest.approx((-201.0 + 169.4) / 93.4)
    assert ret["within_published_spread"]
