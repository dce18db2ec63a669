"""PolicyExplorer: wall-clock checkpoints, and a resume that restores weights and archive."""

from __future__ import annotations

import pytest
import torch

from torchrl_goexplore.policy_explore import PolicyExploreConfig, PolicyExplorer
from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig

TINY = dict(
    num_envs=2,
    num_sil_envs=1,
    hidden=8,
    widths=(2, 2, 2),
    ppo=PolicyExplorePPOConfig(rollout_len=16),
)


def test_checkpoints_by_wall_clock_and_resumes_exactly(tmp_path, monkeypatch):
    config = PolicyExploreConfig(**TINY, checkpoint_every_s=1e-6)
    trainer = PolicyExplorer(config, out=tmp_path)
    saves = []
    original = trainer.save
    monkeypatch.setattr(trainer, "save", lambda *a: saves.append(trainer.frames) or original(*a))
    trainer.train(frames=384)  # 3 batches of 2 envs x 16 steps x 4 frames
    trainer.close()
    assert saves[:3] == [128, 256, 384]  # after every batch (the clock allows), then the end
    resumed = PolicyExplorer.from_checkpoint(tmp_path, ppo={"lr": 1e-3})
    try:
        assert resumed.frames == 384 and resumed.iterations == 3
        assert resumed.config.ppo.lr == 1e-3 and resumed.config.hidden == 8
        assert all(group["lr"] == 1e-3 for group in resumed.optimizer.param_groups)
        for a, b in zip(trainer.actor.state_dict().values(), resumed.actor.state_dict().values()):
            assert torch.equal(a, b)
        assert resumed.archive.cells.tolist() == trainer.archive.cells.tolist()
        for cell in trainer.archive.cells:
            assert resumed.archive.actions(cell).tolist() == trainer.archive.actions(cell).tolist()
        assert list(resumed.returns) == list(trainer.returns)
        resumed.train(frames=512)
        assert resumed.frames == 512 and len(resumed.history) == 4
    finally:
        resumed.close()


def test_bad_worker_and_device_settings_are_named():
    for kwargs, match in [
        (dict(device="gpu0"), "device must name a torch device"),
        (dict(workers=-1), "workers must be >= 0"),
        (dict(workers=4), "workers must be <= 3"),
        (dict(workers=1, backend="mpi"), "backend must be one of"),
        (dict(backend="ray"), "needs workers >= 1"),
        (dict(workers=1, ray_address="auto"), "ray_address needs backend 'ray'"),
    ]:
        with pytest.raises(ValueError, match=match):
            PolicyExploreConfig(**TINY, **kwargs).validate()


def test_worker_processes_draw_goals_from_the_trainers_archive():
    trainer = PolicyExplorer(PolicyExploreConfig(**TINY, workers=2))
    try:
        assert trainer.env is None
        trainer.train(frames=3 * 128)  # 3 batches of 2 envs x 16 steps x 4 frames
        assert trainer.frames == 384 and len(trainer.archive) > 1
        known = set(trainer.archive.cells.tolist())
        batches = [trainer.collect() for _ in range(2)]
        for batch in batches:
            assert batch.shape == (3, 16)  # 2 exploring envs, then the SIL actor
            assert set(batch["final_goal"][:2].unique().tolist()) <= known
        # the workers' archives are the trainer's: they draw goals other than the start
        assert any(bool(b["return_attempt"][:2].any()) for b in batches)
        # and they act with the trainer's latest weights
        with torch.no_grad():
            for p in trainer.critic.parameters():
                p.zero_()
        trainer.collector.update_policy_weights_(trainer.policy)
        assert (trainer.collect()["state_value"] == 0).all()
    finally:
        trainer.close()
