"""train_methods --backend ray: a policy trained as a Ray task (on a local cluster of 2 CPUs) is
shipped back, swapped in whole, and equal weight for weight to the same training run locally."""

import json

import pytest
import torch

from policy_training.train_methods import main


def test_a_ray_task_trains_the_policy_a_local_process_trains(tmp_path, capsys):
    import ray

    argv = ["--env", "Pendulum-v1", "--methods", "ppo", "--seeds", "3", "--timesteps", "2048", "--jobs", "1"]
    assert main([*argv, "--out", str(tmp_path / "local")]) == 0
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert main([*argv, "--backend", "ray", "--out", str(tmp_path / "ray")]) == 0
    finally:
        ray.shutdown()
    a, b = (torch.jit.load(str(tmp_path / w / "ppo_s3" / "policy.pt")).state_dict() for w in ("local", "ray"))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert row["backend"] == "ray" and row["exit_code"] == 0 and row["timesteps"] == 2048
    assert not list((tmp_path / "ray").glob(".*partial*"))  # nothing staged is left
    times = json.loads((tmp_path / "ray" / "training_times.json").read_text())
    assert [t["policy"] for t in times] == ["ppo_s3"]


def test_an_address_without_the_ray_backend_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--env", "Pendulum-v1", "--address", "HOST:6379", "--out", str(tmp_path)])
    assert exc.value.code == 2 and "--address 'HOST:6379' is for --backend ray" in capsys.readouterr().err
