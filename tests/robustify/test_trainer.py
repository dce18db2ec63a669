"""Robustifier on the toy corridor: batches, curriculum reports, checkpoints, errors, and the
fast end-to-end check of issue 4 (robustified >= 90% success where plain PPO gets nothing)."""

import json
from dataclasses import fields

import numpy as np
import pytest
import torch

from torchrl_goexplore.data import ArchiveTrajectory, extract_atari_demo, replay_demonstration
from torchrl_goexplore.envs.toy import CorridorCells
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.learning import PPOConfig, compute_advantages, stale_actor_keys
from torchrl_goexplore.learning.update import collection_policy
from torchrl_goexplore.robustify import Robustifier, RobustifyConfig, RobustifyTask

TASK = RobustifyTask("corridor", "corridor", corridor={"length": 6})


PPO_FIELDS = {f.name for f in fields(PPOConfig)}


def _demo(task=TASK):
    env = task.gym_env()
    rewards = np.zeros(len(env.code))
    rewards[-1] = 1.0
    return replay_demonstration(
        task.gym_env, ArchiveTrajectory(env.code.copy(), rewards, 1.0), gamma=0.99, snapshot_every=1
    )


def _config(**kwargs):
    """A small config; PPO settings among ``kwargs`` go to its ``ppo``."""
    base = dict(num_envs=3, num_sil_envs=1, rollout_len=16, lr=1e-3, seed=0)
    base.update(kwargs)
    ppo = {k: base.pop(k) for k in list(base) if k in PPO_FIELDS}
    return RobustifyConfig(ppo=PPOConfig(**ppo), **base)


def test_config_takes_the_task_defaults():
    cfg = RobustifyConfig().resolved(RobustifyTask("montezuma", "ALE/MontezumaRevenge-v5"))
    assert (cfg.ppo.gamma, cfg.lag_window, cfg.extra_coef, cfg.spread) == (0.999, 12, 7.0, 40)
    assert (cfg.sticky_prob, cfg.noop_max) == (0.25, 30)
    cfg = RobustifyConfig(ppo=PPOConfig(gamma=0.5)).resolved(TASK)
    assert cfg.ppo.gamma == 0.5


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(num_envs=0), "num_envs"),
        (dict(num_sil_envs=-1), "num_sil_envs"),
        (dict(minibatches=4), "minibatches"),
        (dict(lr=0.0), "lr"),
    ],
)
def test_bad_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Robustifier(TASK, [_demo()], _config(**kwargs))


def test_no_demos():
    with pytest.raises(ValueError, match="demos"):
        Robustifier(TASK, [], _config())


def test_train_reports_episodes_and_splits_ppo_and_sil_rows(tmp_path):
    trainer = Robustifier(TASK, [_demo()], _config(), out=tmp_path)
    stats = trainer.train(frames=4 * 16 * 4)
    assert trainer.frames == 4 * 16 * 4 and trainer.iterations == 4
    assert {"loss_objective", "loss_critic", "loss_sil_policy", "loss_l2"} <= set(stats)
    reported = trainer.curriculum.trials.sum() + trainer.curriculum.virtual_frames[1]
    assert reported > 0  # finished training episodes reached the curriculum
    assert 0 < trainer.policy_frames < trainer.frames  # SIL rows and warm-up are masked
    assert (tmp_path / "checkpoint.pt").exists() and (tmp_path / "curriculum.png").exists()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["frames"] == trainer.frames
    trainer.close()


def test_no_sil_and_plain_ppo_have_no_sil_rows():
    trainer = Robustifier(TASK, [_demo()], _config(sil_coef=0.0))
    assert trainer.env.batch_size[0] == 3
    trainer.close()
    trainer = Robustifier(TASK, [_demo()], _config(curriculum=False))
    assert trainer.env.batch_size[0] == 3 and float(trainer.virtual_prob) == 1.0
    trainer.train(frames=48)
    assert trainer.curriculum.trials.sum() == 0  # every episode started at the true start
    trainer.close()


def test_checkpoint_resume_round_trip(tmp_path):
    demo = _demo()
    trainer = Robustifier(TASK, [demo], _config(), out=tmp_path)
    trainer.train(frames=128)
    trainer.save()
    state = trainer.curriculum.state_dict()
    params = [p.detach().clone() for p in trainer.actor.parameters()]
    frames = trainer.frames
    trainer.close()
    resumed = Robustifier.from_checkpoint(tmp_path, [demo])
    assert resumed.frames == frames
    assert torch.equal(resumed.curriculum.start_points, state["start_points"])
    assert torch.equal(resumed.curriculum.trials, state["trials"])
    assert torch.equal(resumed.start_points, state["start_points"])
    for p, q in zip(params, resumed.actor.parameters()):
        assert torch.equal(p, q)
    resumed.train(frames=64)
    assert resumed.frames == frames + 64
    resumed.close()
    assert resumed.optimizer.param_groups[0]["lr"] == trainer.config.ppo.lr
    slower = Robustifier.from_checkpoint(tmp_path, [demo], ppo={"lr": 1e-5})
    assert slower.config.ppo.lr == 1e-5 and slower.optimizer.param_groups[0]["lr"] == 1e-5
    assert slower.optimizer.state_dict()["state"]  # Adam's moments kept
    slower.close()
    with pytest.raises(ValueError, match="unknown config"):
        Robustifier.from_checkpoint(tmp_path, [demo], colour="red")


def test_collection_policy_skips_a_shared_torso():
    from torchrl_goexplore.modules import make_atari_actor_critic

    actor, critic, _ = make_atari_actor_critic(4, hidden=16, widths=(4, 4, 4))
    policy = collection_policy(actor, critic)
    calls = []
    critic.body.register_forward_hook(lambda *a: calls.append(1))
    from tensordict import TensorDict

    td = TensorDict(
        {
            "pixels": torch.zeros(2, 12, 105, 80, dtype=torch.uint8),
            "is_init": torch.ones(2, 1, dtype=torch.bool),
        },
        [2],
    )
    out = policy(td)
    assert "state_value" in out.keys() and calls == []  # the critic reused the features
    critic(out.exclude("features"))
    assert calls == [1]


def test_fast_end_to_end_robustification_beats_plain_ppo():
    """Issue 4's CI check: explore the corridor, extract one demo, robustify, evaluate."""
    torch.set_num_threads(1)
    task = RobustifyTask("corridor", "corridor", corridor={"length": 20})
    collector = GoExploreCollector(
        task.gym_env,
        cell_repr=CorridorCells(),
        frames_per_batch=480,
        steps=30,
        frames_per_step=1,
        seed=0,
    )
    for _ in collector:
        if (collector.archive.stats().get("max_score") or 0) >= 1:
            break
    demo = replay_demonstration(
        task.gym_env, extract_atari_demo(collector.archive), gamma=0.99, snapshot_every=1
    )
    collector.close()
    results = {}
    for name, curriculum in (("robustified", True), ("plain", False)):
        config = RobustifyConfig(
            num_envs=8, num_sil_envs=1, curriculum=curriculum, warmup=0, seed=0,
            ppo=PPOConfig(rollout_len=32, lr=1e-3, entropy_coeff=1e-3),
        )  # fmt: skip
        trainer = Robustifier(task, [demo], config)
        trainer.train(frames=30_000)
        results[name] = trainer.evaluate(100, num_envs=10)
        if curriculum:
            assert trainer.curriculum.done()  # the start point reached the true start
        trainer.close()
    assert results["robustified"]["success_rate"] >= 0.9
    assert results["plain"]["success_rate"] == 0.0


def test_parallel_env_workers_read_the_moved_start_points():
    demo = _demo()
    config = _config(num_envs=2, env_workers=2, check_every=20, spread=1, later_prob=0.0)
    trainer = Robustifier(TASK, [demo], config)
    trainer.train(frames=48 * 12)
    assert trainer.curriculum.start_points[0] < len(demo) - 1  # it moved back
    # the workers started episodes at the new points: reported starts below the first one
    assert trainer.curriculum.trials[0, : len(demo) - 2].sum() > 0
    trainer.close()


def test_shared_transforms_keep_per_env_episode_scores():
    """The episode score runs on the batched env: partial resets must restart it per env."""
    trainer = Robustifier(TASK, [_demo()], _config(num_sil_envs=0, rollout_len=40))
    names = [type(t).__name__ for t in trainer.env.transform]
    assert "RewardSum" in names and "InitTracker" in names
    threads = torch.get_num_threads()
    batch = trainer.collect()
    assert torch.get_num_threads() == threads  # the collection thread count was restored
    reward = batch["next", "reward"][..., 0]
    score = batch["next", "episode_score"][..., 0]
    done = batch["next", "done"][..., 0]
    assert done.any()  # episodes ended inside the batch
    for b in range(reward.shape[0]):
        running = 0.0
        for t in range(reward.shape[1]):
            if batch["is_init"][b, t]:
                running = 0.0
            running += float(reward[b, t])
            assert float(score[b, t]) == pytest.approx(running)
    trainer.close()


def _hand_advantages(trainer, batch):
    """The trainer's GAE before TorchRL's estimator: recorded values, every done terminal."""
    from torchrl.objectives.value.functional import generalized_advantage_estimate

    value = batch["state_value"]
    with torch.no_grad():
        last = batch["next"][:, -1].clone()
        if "is_init" not in last.keys():
            last["is_init"] = torch.zeros_like(last["done"])
        bootstrap = trainer.critic(last)["state_value"]
    next_value = torch.cat([value[:, 1:], bootstrap.unsqueeze(1)], 1)
    done = batch["next", "done"]
    cfg = trainer.config
    return generalized_advantage_estimate(
        cfg.ppo.gamma,
        cfg.ppo.lmbda,
        value,
        next_value,
        batch["next", "reward"],
        done,
        done,
        time_dim=-2,
    )


def test_torchrl_gae_reproduces_the_hand_computation_and_bootstraps_only_truncations():
    config = _config(num_envs=4, num_sil_envs=0, rollout_len=64, warmup=0)
    trainer = Robustifier(TASK, [_demo()], config)
    batch = trainer.collect().exclude(*stale_actor_keys(trainer.actor))
    nxt = batch["next"]
    truncated = (nxt["truncated"] & ~nxt["terminated"]).squeeze(-1)
    assert truncated[:, :-1].any() and nxt["terminated"].any()  # both kinds of episode end
    adv, target = _hand_advantages(trainer, batch)
    default = batch.clone()
    compute_advantages(default, trainer.loss, trainer.critic)
    assert torch.equal(default["advantage"], adv) and torch.equal(default["value_target"], target)

    trainer.loss.bootstrap_truncated = True
    boot = batch.clone()
    compute_advantages(boot, trainer.loss, trainer.critic)
    cfg = trainer.config
    done = nxt["done"].float()

    def deltas(a):  # delta_t = A_t - gamma * lambda * (1 - done_t) * A_{t+1}
        following = torch.cat([a[:, 1:], torch.zeros_like(a[:, :1])], 1)
        return a - cfg.ppo.gamma * cfg.ppo.lmbda * (1 - done) * following

    with torch.no_grad():
        states = nxt[truncated].clone()
        last_value = trainer.critic(states)["state_value"]
    expected = torch.zeros_like(adv)
    expected[truncated] = cfg.ppo.gamma * last_value
    gap = deltas(boot["advantage"]) - deltas(default["advantage"])
    torch.testing.assert_close(gap, expected, rtol=0, atol=1e-5)
    assert (gap[truncated].abs() > 0).all()  # the corridor critic's values are not zero
    trainer.close()


def test_learner_device_is_checked_and_used(tmp_path):
    with pytest.raises(ValueError, match="device must name a torch device"):
        Robustifier(TASK, [_demo()], _config(device="gpu zero"))
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    for device in devices:
        trainer = Robustifier(TASK, [_demo()], _config(device=device), out=tmp_path / device)
        trainer.train(frames=2 * 4 * 16)
        assert trainer.frames == 128
        params = list(trainer.loss.parameters())
        assert all(p.device.type == device for p in params)
        assert trainer.evaluate(episodes=2)["episodes"] == 2
        trainer.close()
        resumed = Robustifier.from_checkpoint(tmp_path / device, [_demo()], device="cpu")
        assert resumed.frames == 128 and resumed.config.device == "cpu"
        resumed.close()


def test_collection_in_worker_processes():
    with pytest.raises(ValueError, match="workers must be >= 0"):
        Robustifier(TASK, [_demo()], _config(workers=-1))
    with pytest.raises(ValueError, match="cannot both be set"):
        Robustifier(TASK, [_demo()], _config(workers=2, env_workers=1))
    trainer = Robustifier(TASK, [_demo()], _config(workers=2))
    try:
        assert trainer.env is None and trainer.frames_per_batch == 4 * 16
        trainer.train(frames=2 * trainer.frames_per_batch)
        assert trainer.frames == 128 and trainer.iterations == 2
        batch = trainer.collect()
        assert batch.shape == (4, 16)
        # the one-process row order: 3 training envs, then the SIL actor
        assert not batch["sil_mask"][:3].any() and batch["sil_mask"][3].all()
        assert (batch["state_value"] != 0).any()
        # the workers act with the learner's weights
        with torch.no_grad():
            for p in trainer.critic.parameters():
                p.zero_()
        trainer._send_weights()
        assert (trainer.collect()["state_value"] == 0).all()
    finally:
        trainer.close()


# slow: RolloutCollector on Ray is tested in tests/collectors/test_rollouts.py, the
# trainer's collection workers with processes above; this joins the two (make test-slow)
@pytest.mark.slow
def test_collection_on_ray_actors_reads_the_curriculum_of_the_driver():
    pytest.importorskip("ray", reason="the Ray backend needs the 'ray' extra")
    with pytest.raises(ValueError, match="needs workers >= 1"):
        Robustifier(TASK, [_demo()], _config(backend="ray"))
    with pytest.raises(ValueError, match="backend must be one of"):
        Robustifier(TASK, [_demo()], _config(workers=1, backend="mpi"))
    config = _config(workers=2, backend="ray", later_prob=0.0, spread=0)
    trainer = Robustifier(TASK, [_demo()], config)
    try:
        trainer.train(frames=trainer.frames_per_batch)
        assert trainer.frames == 64 and trainer.iterations == 1
        # the actors start every later episode where the driver's curriculum says
        trainer.start_points.fill_(2)
        trainer.virtual_prob.fill_(0.0)
        batch = trainer.collect()
        assert batch.shape == (4, 16)
        assert not batch["sil_mask"][:3].any() and batch["sil_mask"][3].all()
        # a reset at the last step of the previous batch came before the change
        starts = batch["demo_start"][:3, 1:][batch["is_init"][:3, 1:].squeeze(-1)]
        assert len(starts) > 0 and (starts == 2).all()
        with torch.no_grad():
            for p in trainer.critic.parameters():
                p.zero_()
        trainer._send_weights()
        assert (trainer.collect()["state_value"] == 0).all()
    finally:
        trainer.close()


def test_evaluation_and_close_keep_the_torch_thread_count():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        trainer = Robustifier(TASK, [_demo()], _config())
        trainer.evaluate(episodes=3, num_envs=3)
        assert torch.get_num_threads() == 1
        trainer.close()
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_evaluation_repeats_with_its_seed_and_leaves_the_global_generator():
    trainer = Robustifier(TASK, [_demo()], _config())
    try:
        state = torch.get_rng_state()
        first = trainer.evaluate(episodes=6, num_envs=3, max_steps=40, seed=5)
        assert torch.equal(torch.get_rng_state(), state)  # training draws on as before
        torch.rand(10)  # whatever ran in between
        again = trainer.evaluate(episodes=6, num_envs=3, max_steps=40, seed=5)
        for key in ("scores", "mean_length"):
            assert first[key] == again[key], key
    finally:
        trainer.close()


def test_collect_copies_unless_reused():
    """``collect()`` gives a batch the next collection leaves alone; ``reuse=True`` gives
    the collector's buffer, which the next collection overwrites (what ``iteration`` takes)."""
    trainer = Robustifier(TASK, [_demo()], _config())
    kept = trainer.collect()
    kept_steps = kept["next", "episode_steps"].clone()
    buffer = trainer.collect(reuse=True)
    assert not torch.equal(buffer["next", "episode_steps"], kept_steps)  # the episodes went on
    assert torch.equal(kept["next", "episode_steps"], kept_steps)
    again = trainer.collect(reuse=True)
    assert again["observation"].data_ptr() == buffer["observation"].data_ptr()
    trainer.close()
