"""``goexplore robustify --network mlp``: Fetch robustification with TorchRL's MuJoCo PPO
network (feed-forward MLPs, no recurrent state), trained, resumed and evaluated."""

import json

import pytest
import torch

from torchrl_goexplore.cli import main
from torchrl_goexplore.data import DemoBuffer, extract_robotics_demos, replay_demonstration
from torchrl_goexplore.envs import FetchExploreEnvFactory

FETCH = {"env": "FetchPickAndPlace-v4", "cells": "fetch", "seed": 0, "max_episode_steps": 300}


@pytest.fixture(scope="module")
def fetch_demos(fetch_success_archive, tmp_path_factory):
    folder = tmp_path_factory.mktemp("fetch_demos")
    trajectory = extract_robotics_demos(fetch_success_archive, count=1)[0]
    demo = replay_demonstration(
        FetchExploreEnvFactory(seed=0), trajectory, gamma=0.99, snapshot_every=10
    )
    buffer = DemoBuffer(len(demo), scratch_dir=folder / "scratch")
    buffer.add_demo(demo, "scripted")
    buffer.save(folder / "buffer")
    (folder / "report.json").write_text(json.dumps({"exploration": FETCH, "gamma": 0.99}))
    return folder


def test_fetch_robustifies_with_the_feed_forward_network(fetch_demos, tmp_path):
    out = tmp_path / "mlp"
    argv = ["robustify", "--demos", str(fetch_demos), "--out", str(out), "--frames", "96"]
    ppo = ["--num-envs", "2", "--sil-envs", "1", "--rollout-len", "16", "--minibatches", "2"]
    network = ["--network", "mlp", "--hidden", "32", "--vectorized-gae"]
    assert main(argv + ppo + network + ["--eval-every", "100000"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["ppo"]["vectorized_gae"] is True
    assert summary["task"]["network"] == "mlp" and summary["task"]["hidden"] == 32
    assert summary["frames"] == 96  # 3 envs (2 + 1 SIL) x 16 steps a batch
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    actor_keys = " ".join(state["actor"])
    assert "state_independent_scale" in actor_keys and "gru" not in actor_keys.lower()
    assert main(["robustify", "--resume", str(out), "--frames", "48"]) == 0
    assert json.loads((out / "summary.json").read_text())["frames"] == 144
    ev = tmp_path / "eval"
    argv = ["evaluate", "--checkpoint", str(out), "--episodes", "2", "--out", str(ev)]
    assert main(argv + ["--num-envs", "2", "--max-steps", "20"]) == 0
    assert len(json.loads((ev / "summary.json").read_text())["scores"]) == 2


def test_the_feed_forward_network_is_refused_where_the_task_has_no_such_network(
    demos_dir, tmp_path, capsys
):
    out = tmp_path / "corridor"
    argv = ["robustify", "--demos", str(demos_dir), "--out", str(out), "--frames", "8"]
    with pytest.raises(SystemExit, match="network 'mlp' applies to fetch and maze tasks only"):
        main(argv + ["--network", "mlp"])
    assert not out.exists()
    with pytest.raises(SystemExit):
        main(argv + ["--network", "lstm"])
    assert "invalid choice: 'lstm'" in capsys.readouterr().err
