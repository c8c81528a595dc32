"""``run_suite --quick``: CI-1, CI-2 and CI-3 end to end, checked against what the bags hold."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from analyzer_node import metrics
from planar_quad_eval import report_diff
from planar_quad_eval import suite as run_suite
from planar_quad_eval.graph.launcher import ros2_executable
from planar_quad_eval.protocols.synthetic.family import FAMILIES

pytestmark = pytest.mark.graph


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    out = tmp_path_factory.mktemp("suite") / "run"
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    proc = subprocess.run(
        [ros2_executable(), "run", "planar_quad_eval", "run_suite", "--quick", "--out", str(out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=540,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, json.loads((out / "report.json").read_text()), proc


def test_report_has_every_protocol_and_the_paper_beside_it(suite):
    out, rep, proc = suite
    assert {"ci1", "ci2", "ci3"} <= set(rep)
    for name in ("report.md", "ci1.png", "ci2.png", "ci3_fig4.png"):
        assert (out / name).stat().st_size > 0
    md = (out / "report.md").read_text()
    assert "0.97 [0.958, 0.985]" in md and "87.67" in md and "89.77 ± 0.34" in md
    assert "Two-share reading" in md and "RMS figures" in md and "Best combination" in md
    assert "CI-3 graph runs" in proc.stderr  # the progress bar
    assert set(rep["synthetic_families"]) == {"table2", "shear3d"} and rep["reproducing_family"] == "table2"
    for key, c1 in rep["ci1"]["families"].items():
        assert (
            len(c1["alphas"]) == 21
            and len(c1["kappa_v"]) == len(c1["trace_sigma"]) == len(c1["g_peak"]) == 21
        )
        # the correlation of the two series the report gives, recomputed here (on their values
        # or their logs, whichever the protocol reports)
        k, tr = np.asarray(c1["kappa_v"]), np.asarray(c1["trace_sigma"])
        pearson = [np.corrcoef(k, tr)[0, 1], np.corrcoef(np.log(k), np.log(tr))[0, 1]]
        assert min(abs(c1["corr_trace"] - p) for p in pearson) < 1e-9, (c1["corr_trace"], pearson)
        assert len(c1["corr_trace_ci"]) == 2
        spec = rep["synthetic_families"][key]
        a10 = np.asarray(spec["a_cl"]["10"])
        assert np.allclose(np.sort(np.linalg.eigvals(a10).real), np.sort(spec["lambda"]))
    for s in rep["ci3"]["structure"].values():
        # recomputed from the reported closed loop: rho, kappa(V) of unit eigenvectors, and
        # G_peak = max_k ||A^k||_2 (k up to 2000 covers these loops' decay)
        a = np.asarray(s["a_cl"])
        assert a.shape == (6, 6) and s["rho"] == pytest.approx(max(abs(np.linalg.eigvals(a))), rel=1e-9)
        assert s["kappa_v"] == pytest.approx(np.linalg.cond(np.linalg.eig(a)[1]), rel=1e-6)
        powers, g = np.eye(6), 1.0
        for _ in range(2000):
            powers = powers @ a
            g = max(g, np.linalg.norm(powers, 2))
        assert s["g_peak"] == pytest.approx(g, rel=1e-9)
    for r in rep["ci3"]["rows"]:
        assert {"action_var_reduction_pct", "cov_reduction_pct", "scenario", "noise_level", "seed"} <= set(r)
        assert {"state_rms", "position_rms", "pitch_rms", "control_rms"} <= set(r["white"])
    assert all(Path(r["bag"]).joinpath("metadata.yaml").exists() for r in rep["ci3"]["runs"])
    assert {r["beta_tag"] for r in rep["ci3"]["rows"]} == {"stated", "retention"}


def test_ci1_holds_eigenvalues_and_rho_fixed_across_the_sweep(suite):
    for key, c1 in suite[1]["ci1"]["families"].items():
        ev = np.asarray(c1["eigenvalues"])
        assert np.max(np.abs(ev - np.sort(FAMILIES[key].eigenvalues))) <= 1e-12
        assert np.ptp(c1["rho"]) <= 1e-12 and abs(c1["rho"][0] - 0.93) <= 1e-12
        assert np.all(np.diff(c1["g_peak"]) >= -1e-9)  # more shear, more transient gain


def test_ci2_leaves_the_structural_gain_unchanged(suite):
    for fam in suite[1]["ci2"]["families"].values():
        for r in fam["conventions"].values():
            assert r["white"]["g_peak"] == r["filtered"]["g_peak"]
            assert r["action_var_reduction_pct"] > 0


def test_ci3_graph_runs_match_the_reference_and_noise_0_reduces_nothing(suite):
    c3 = suite[1]["ci3"]
    assert all(r["ok"] for r in c3["runs"]) and all(r["max_abs_diff_vs_reference"] == 0 for r in c3["runs"])
    assert len({r["domain"] for r in c3["runs"]}) >= 2  # each graph worker leased its own domain
    zero = [r for r in c3["rows"] if r["noise_level"] == 0 and r["mode"] == "injection"]
    assert zero and all(r["action_var_reduction_pct"] == 0 and r["cov_reduction_pct"] == 0 for r in zero)
    noisy = [r for r in c3["rows"] if r["noise_level"] > 0 and r["mode"] == "injection"]
    assert all(r["perturbation_var_reduction_pct"] > 0 for r in noisy)
    agg = [a for a in c3["aggregate"] if a["noise_level"] == 0 and a["mode"] == "injection"]
    assert all(a["action_var_reduction_pct"]["mean"] == 0 for a in agg)


def test_a_bags_statistics_recomputed_independently_equal_the_report(suite):
    c3 = suite[1]["ci3"]
    run = next(
        r
        for r in c3["runs"]
        if r["noise_level"] > 0 and r["beta_tag"] == "stated" and r["mode"] == "injection"
    )
    store = get_typestore(Stores.ROS2_KILTED)
    states, u_app, ends = {}, {}, {}
    with AnyReader(
        [Path(run["bag"])], default_typestore=store
    ) as reader:  # generic deserialisation, not planar_quad_common.cdr
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/quad/fleet/state" and msg.batch != 2**32 - 1:
                for i, (s, e) in enumerate(zip(msg.seed, msg.episode, strict=True)):
                    states.setdefault((s, e), {})[msg.step] = msg.state[6 * i : 6 * i + 6]
            elif conn.topic == "/quad/fleet/cmd" and msg.batch != 2**32 - 1:
                for i, (s, e) in enumerate(zip(msg.seed, msg.episode, strict=True)):
                    u_app.setdefault((s, e), {}).setdefault(msg.step, msg.u[2 * i : 2 * i + 2])
            elif conn.topic == "/quad/episode" and msg.status != 0:
                ends[(msg.seed, msg.episode)] = msg
    groups = [g for g in c3["groups"] if run["bag"] in g["bags"]]
    assert groups
    for g in groups:
        keys = sorted(k for k in ends if k[0] == g["seed"])
        x = np.stack([[states[k][t] for t in range(g["horizon"] + 1)] for k in keys])
        u = np.stack([[u_app[k][t] for t in range(g["horizon"])] for k in keys])
        assert g["n_episodes"] == len(keys)
        assert g["metrics"]["trace_sigma_x"]["mean"] == pytest.approx(
            metrics.trace_state_covariance(x).mean(), rel=1e-12
        )
        assert g["metrics"]["action_var"]["mean"] == pytest.approx(
            metrics.action_variance(u).mean(), rel=1e-12
        )
        assert g["metrics"]["peak_state_norm"]["mean"] == pytest.approx(
            metrics.peak_state_norm(x).mean(), rel=1e-12
        )


def test_the_quick_suite_on_a_local_ray_cluster_gives_the_local_backends_report(suite, tmp_path):
    """``--backend ray`` on a local Ray cluster of 2 CPUs: every graph run in a Ray actor holding
    its graph worker, and the CI-3 report value for value that of the local backend (the
    fixture's run). Retries may differ between the two; nothing else may."""
    import ray

    from planar_quad_eval.graph.backends import RayBackend
    from planar_quad_eval.graph.execute import execute
    from planar_quad_eval.protocols.ci3.cli import QUICK
    from planar_quad_eval.protocols.ci3.plan import CI3Plan

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        out = tmp_path / "ray"
        assert run_suite.main(["--quick", "--only", "ci3", "--backend", "ray", "--out", str(out)]) == 0
        # where an actor cannot see --out, each run's folder comes back to the driver (one
        # actor: its graph's start-up is most of this part)
        backend = RayBackend(1, ship_bags=True)
        try:
            small = CI3Plan(**{**QUICK, "scenarios": ["nominal_hover"], "noise_levels": [0.2]})
            small.modes, small.betas = ["injection"], ["stated"]
            shipped = execute(small, tmp_path / "shipped", backend)
        finally:
            backend.close()
    finally:
        ray.shutdown()
    assert len(shipped) == 2 and all(r.ok and r.max_abs_diff_vs_reference == 0 for r in shipped)
    for r in shipped:
        assert Path(r.bag).parent == tmp_path / "shipped" / r.name
        assert (Path(r.bag) / "metadata.yaml").exists() and (Path(r.bag).parent / "logs").is_dir()
    local, on_ray = suite[1], json.loads((out / "report.json").read_text())
    assert on_ray["backend"] == "ray" and local["backend"] == "local"
    assert all(r["ok"] and r["max_abs_diff_vs_reference"] == 0 for r in on_ray["ci3"]["runs"])
    ignore = report_diff.VOLATILE | {"attempts", "retried_because"}
    differ, one_sided = report_diff.diff(local["ci3"], on_ray["ci3"], ignore)
    assert not differ and not one_sided, (differ[:10], one_sided[:10])
