"""RobustifyBatchedEnv against the SerialEnv of transformed envs: same outputs, same seeds."""

import numpy as np
import pytest
import torch

from torchrl_goexplore.data import ArchiveTrajectory, replay_demonstration
from torchrl_goexplore.robustify import RobustifyConfig, RobustifyTask
from torchrl_goexplore.robustify.batched import RobustifyBatchedEnv
from torchrl_goexplore.robustify.envs import make_robustify_env


def _demo(task, actions, score=0.0, snapshot_every=10):
    rewards = np.zeros(len(actions))
    rewards[-1] = score
    trajectory = ArchiveTrajectory(np.asarray(actions), rewards, score)
    return replay_demonstration(task.gym_env, trajectory, snapshot_every=snapshot_every)


def _assert_same(a, b, where):
    keys_a, keys_b = set(a.keys(True, True)), set(b.keys(True, True))
    assert keys_a == keys_b, f"{where}: keys differ: {keys_a ^ keys_b}"
    for key in keys_a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, msg=f"{where}: {key}")


def demos_replayed(demos):
    """Whether a restore replays actions (snapshots sparser than every step)."""
    return any(int(d["snapshot_every"][0]) > 1 for d in demos)


def _count_resets(envs):
    """Counts the gymnasium resets of ``envs`` in the list it returns (one entry per env)."""
    counts = [0] * len(envs)
    for b, env in enumerate(envs):

        def counted(*args, _reset=env.reset, _b=b, **kwargs):
            counts[_b] += 1
            return _reset(*args, **kwargs)

        env.reset = counted
    return counts


def _compare(task, demos, config, actions, starts, virtual, resets=None):
    """Steps both stacks with the same actions (resetting done envs) and compares them;
    ``resets`` (a list) receives the batched env's gymnasium resets of each env."""
    envs = {
        stack: make_robustify_env(
            task, demos, torch.tensor(starts), torch.tensor([virtual]), config, stack=stack
        )
        for stack in ("batched", "serial")
    }
    if resets is not None:
        counts = _count_resets(envs["batched"].base_env.envs)
    try:
        assert isinstance(envs["batched"].base_env, RobustifyBatchedEnv)
        for name in ("full_observation_spec", "full_action_spec", "full_done_spec"):
            assert getattr(envs["batched"], name) == getattr(envs["serial"], name), name
        tds = {k: env.reset() for k, env in envs.items()}
        _assert_same(tds["batched"], tds["serial"], "reset")
        dones = 0
        for t, action in enumerate(actions):
            outs = {}
            for k, env in envs.items():
                outs[k], tds[k] = env.step_and_maybe_reset(tds[k].set("action", action.clone()))
            _assert_same(outs["batched"], outs["serial"], f"step {t}")
            _assert_same(tds["batched"], tds["serial"], f"after step {t}")
            dones += int(outs["batched"]["next", "done"].sum())
        # starts restored from memory (StartSnapshots) equal the transforms' replayed ones
        assert envs["batched"].base_env.start_states.hits > 0 or not demos_replayed(demos)
        if resets is not None:
            resets[:] = counts
        return dones, outs["batched"]
    finally:
        for env in envs.values():
            env.close(raise_if_closed=False)


def test_corridor_same_as_serial_stack():
    task = RobustifyTask("corridor", "corridor", corridor={"length": 5})
    demo = _demo(task, task.gym_env().code.copy(), score=1.0, snapshot_every=1)
    config = RobustifyConfig(num_envs=3, num_sil_envs=2, sticky_prob=0.5, warmup=2, seed=3)
    config = config.resolved(task)
    rng = np.random.default_rng(0)
    actions = [torch.as_tensor(rng.integers(0, 4, 5)) for _ in range(300)]
    dones, _ = _compare(task, [demo], config, actions, [3], virtual=0.3)
    assert dones > 20  # many episodes: virtual and demo starts, SIL segments, budgets


def test_fetch_same_as_serial_stack():
    task = RobustifyTask("fetch", "FetchPickAndPlace-v4", max_episode_steps=40)
    rng = np.random.default_rng(1)
    demo = _demo(task, rng.uniform(-1, 1, (30, 4)).astype(np.float32))
    demo["score"][20:] = 1.0  # a demo score the policy lags behind: lag cuts happen
    config = RobustifyConfig(num_envs=2, num_sil_envs=1, warmup=4, seed=1).resolved(task)
    assert config.noise_std > 0 and config.sticky_prob > 0
    actions = [
        torch.as_tensor(rng.uniform(-1.3, 1.3, (3, 4)), dtype=torch.float32) for _ in range(100)
    ]
    dones, out = _compare(task, [demo], config, actions, [25], virtual=0.4)
    assert dones >= 3
    assert out["next", "observation"].dtype == torch.float32  # after the shared pipeline


def test_montezuma_same_as_serial_stack():
    task = RobustifyTask("montezuma", "ALE/MontezumaRevenge-v5", hidden=16, widths=(4, 4, 4))
    rng = np.random.default_rng(2)
    demo = _demo(task, np.repeat(rng.integers(0, 18, 10), 5))
    demo["score"][30:] = 100.0
    config = RobustifyConfig(num_envs=2, num_sil_envs=1, warmup=8, noop_max=6, seed=2)
    config = config.resolved(task)
    actions = [torch.as_tensor(rng.integers(0, 18, 3)) for _ in range(70)]
    resets = []
    dones, out = _compare(task, [demo], config, actions, [40], virtual=0.5, resets=resets)
    assert dones >= 3
    assert out["next", "pixels"].shape == (3, 12, 105, 80)  # 4 stacked RGB frames
    # a demonstration start restores without the ALE reset before it (the serial stack
    # resets first), and the episodes are the same
    assert sum(resets) < dones + 3
    assert all(r >= 1 for r in resets)


def test_robustify_env_checks_its_arguments():
    task = RobustifyTask("corridor", "corridor", corridor={"length": 4})
    demo = _demo(task, task.gym_env().code.copy(), score=1.0, snapshot_every=1)
    config = RobustifyConfig().resolved(task)
    starts, virtual = torch.tensor([3]), torch.tensor([0.0])
    with pytest.raises(ValueError, match="stack must be one of"):
        make_robustify_env(task, [demo], starts, virtual, config, stack="threads")
    with pytest.raises(ValueError, match="roles must be"):
        RobustifyBatchedEnv(task, [demo], starts, virtual, config, ["train", "eval"], [0, 1])
    with pytest.raises(ValueError, match="seeds has 1 entries for 2 roles"):
        RobustifyBatchedEnv(task, [demo], starts, virtual, config, ["train", "sil"], [0])
    with pytest.raises(ValueError, match="start_points has 2 entries"):
        RobustifyBatchedEnv(task, [demo], torch.tensor([1, 2]), virtual, config, ["sil"], [0])


@pytest.mark.parametrize("kind", ["corridor", "fetch"])
def test_collected_batches_same_as_serial_stack_and_plain_policy(kind):
    """What the trainer collects: the batched env with the StepPolicy against the
    SerialEnv of transformed envs with the TensorDictSequential policy, same seeds.
    (Montezuma's Revenge: the env in ``test_montezuma_same_as_serial_stack``, the policy in
    ``tests/modules/test_step_policy.py``; a collector over its frame specs takes seconds
    to build.)"""
    from torchrl.collectors import Collector

    from torchrl_goexplore.modules.step_policy import StepPolicy
    from torchrl_goexplore.robustify.tasks import make_networks

    rng = np.random.default_rng(4)
    if kind == "corridor":
        task = RobustifyTask("corridor", "corridor", corridor={"length": 5})
        demo = _demo(task, task.gym_env().code.copy(), score=1.0, snapshot_every=1)
        start = 3
    else:
        task = RobustifyTask("fetch", "FetchPickAndPlace-v4", max_episode_steps=40)
        demo = _demo(task, rng.uniform(-1, 1, (30, 4)).astype(np.float32))
        start = 25
    config = RobustifyConfig(num_envs=2, num_sil_envs=1, warmup=4, seed=5).resolved(task)
    torch.manual_seed(0)
    _, _, policy = make_networks(task)
    assert isinstance(policy, StepPolicy)
    batches = []
    for stack, collect_policy in (("batched", policy), ("serial", policy.policy)):
        env = make_robustify_env(
            task, [demo], torch.tensor([start]), torch.tensor([0.3]), config, stack=stack
        )
        torch.manual_seed(7)
        collector = Collector(env, collect_policy, frames_per_batch=3 * 40, total_frames=-1)
        it = iter(collector)
        batches.append([next(it) for _ in range(2)])
        collector.shutdown()
        env.close(raise_if_closed=False)
    for i, (fast, slow) in enumerate(zip(*batches, strict=True)):
        _assert_same(fast, slow, f"batch {i}")
    assert bool(batches[0][1]["next", "done"].any())
