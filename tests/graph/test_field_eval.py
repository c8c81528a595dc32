"""field_eval, the field benchmark through the graph: every policy of a task folder under the
deployment conditions, the report's paired-by-seed numbers, our rows beside ASAP's Table 2, and
bad command lines refused before any graph run."""

from __future__ import annotations

import json
import shutil

import pytest

from planar_quad_eval.protocols.field.cli import main
from policy_node.folders import field_root

pytestmark = pytest.mark.graph

SHIPPED = field_root() / "Pendulum-v1"


def _folder(tmp_path):
    """Two shipped PPO seeds, and the same two files again under a second method's name: a method
    identical to the base, seed by seed."""
    root = tmp_path / "policies"
    for seed in (0, 1):
        shutil.copytree(SHIPPED / f"ppo_s{seed}", root / f"ppo_s{seed}")
        shutil.copytree(SHIPPED / f"ppo_s{seed}", root / f"ppo_twin_s{seed}")
    return root


def test_quick_field_eval_pairs_by_seed_and_sets_our_rows_beside_the_published(tmp_path):
    root, out = _folder(tmp_path), tmp_path / "eval"
    argv = ["--env", "Pendulum-v1", "--policies", str(root), "--quick", "--noises", "none", "--out", str(out)]
    assert main(argv) == 0
    rep = json.loads((out / "report.json").read_text())
    conditions = ["none", "smoother_0.5", "butterworth", "rate_limit"]
    assert rep["graph_runs"] == 4 * len(conditions) and rep["all_equal_to_reference"]
    cells = rep["cells"]["none"]
    assert list(cells) == conditions
    for cond in conditions:
        base, twin = cells[cond]["ppo"], cells[cond]["ppo_twin"]
        for metric in ("return", "smoothness"):
            # the twin is the base, file for file: the same episodes give the same numbers
            assert twin[metric]["per_seed"] == base[metric]["per_seed"] and len(base[metric]["per_seed"]) == 2
            assert twin[f"vs_base_{metric}_pct"]["mean"] == 0.0 and twin[f"vs_base_{metric}_pct"]["ci"] == [
                0,
                0,
            ]
        if cond != "none":
            d = base["vs_none_smoothness_pct"]
            seeds = base["smoothness"]["per_seed"]
            undeployed = cells["none"]["ppo"]["smoothness"]["per_seed"]
            by_hand = [seeds[s] - undeployed[s] for s in seeds]
            ref = sum(undeployed.values()) / len(undeployed)
            assert d["mean"] == pytest.approx(100 * sum(by_hand) / len(by_hand) / abs(ref))
    repro = {r["method"]: r for r in rep["reproduction"]}
    assert repro["ppo"]["smoothness"]["published"] == [0.383, 0.102]  # ASAP Table 2, Pendulum PPO
    assert "published" not in repro["ppo_twin"]["smoothness"]
    floor = rep["answers"]["none"]["return_floor"]
    best = rep["answers"]["none"]["best_deployed"]
    assert best is None or best["return"]["mean"] >= floor
    md = (out / "report.md").read_text()
    assert (
        "ASAP's Table 2" in md and "| ppo_twin | rate_limit |" in md and (out / "field_pareto.png").is_file()
    )


def test_bad_command_lines_are_refused_before_any_run(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["--env", "Pendulum-v1", "--policies", str(tmp_path / "empty"), "--out", str(out)]) == 2
    assert "no complete policy folder <method>_s<seed>/" in capsys.readouterr().err
    root = _folder(tmp_path)
    assert (
        main(
            [
                "--env",
                "Pendulum-v1",
                "--policies",
                str(root),
                "--methods",
                "ppo",
                "ppo_asap",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    assert "--methods ppo_asap: no complete policy of it" in capsys.readouterr().err
    assert main(["--env", "Pendulm-v1", "--policies", str(root), "--out", str(out)]) == 2
    assert "close: Pendulum-v1" in capsys.readouterr().err
    assert main(["--env", "Pendulum-v1", "--policies", str(root), "--episodes", "0", "--out", str(out)]) == 2
    assert "--episodes 0" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())
