"""BackwardStartTransform on a real ALE env: warm-up replay, masking, budget, lag."""

import numpy as np
import pytest
import torch
from torchrl.envs import Compose, GymWrapper, TransformedEnv

from torchrl_goexplore.data import ArchiveTrajectory, replay_demonstration
from torchrl_goexplore.envs import AtariExploreEnvFactory, StateRestoreTransform
from torchrl_goexplore.robustify import VIRTUAL_DEMO, BackwardStartTransform

MR = "ALE/MontezumaRevenge-v5"
FACTORY = AtariExploreEnvFactory(MR, end_on_life_loss=False)


@pytest.fixture(scope="module")
def demo():
    rng = np.random.default_rng(0)
    actions = np.repeat(rng.integers(0, 18, 12), 5)  # 60 steps of held random actions
    return replay_demonstration(
        FACTORY, ArchiveTrajectory(actions, np.zeros(60), 0.0), snapshot_every=10
    )


def _env(demos, start, virtual=0.0, **kwargs):
    transform = BackwardStartTransform(
        demos,
        torch.tensor([start] * len(demos)),
        torch.tensor([virtual]),
        spread=0,
        later_prob=0.0,
        **kwargs,
    )
    return TransformedEnv(GymWrapper(FACTORY()), Compose(StateRestoreTransform(), transform))


def _policy_step(env, td, action=0):
    td = env.step(td.set("action", env.action_spec.encode(action)))
    return td, env.step_mdp(td)


def test_warmup_replays_demo_actions_and_masks_them(demo):
    env = _env([demo], start=30, warmup=10, extra_coef=0.0)
    td = env.reset()
    assert int(td["demo_id"]) == 0 and int(td["demo_start"]) == 30
    assert torch.equal(td["observation"], demo["observation"][20])
    assert not bool(td["loss_mask"])
    masks = []
    for k in range(10):
        masks.append(bool(td["loss_mask"]))  # the mask of the action about to be taken
        out, td = _policy_step(env, td, action=0)  # the policy says NOOP; the demo wins
        if 21 + k < 60:
            assert torch.equal(out["next", "observation"], demo["observation"][21 + k])
    assert masks == [False] * 10
    assert bool(td["loss_mask"])  # from the start point on, the policy acts
    out, td = _policy_step(env, td)
    assert bool(out["loss_mask"]) and bool(td["loss_mask"])


def test_budget_is_remaining_length_plus_extra(demo):
    env = _env([demo], start=50, warmup=0, extra_coef=0.0)  # extra = floor(e^0) = 1
    td = env.reset()
    steps = 0
    while True:
        out, td = _policy_step(env, td)
        steps += 1
        if bool(out["next", "done"]):
            break
    assert steps == (60 - 50) + 1 + 1  # Algorithm 2 ends it once the budget goes below 0
    assert bool(out["next", "truncated"])


def test_lagging_behind_the_demo_score_ends_the_episode(demo):
    lagging = demo.clone()
    lagging["score"][40:] = 100.0  # pretend the demo scored at step 40
    env = _env([lagging], start=20, warmup=0, extra_coef=7.0, lag_window=5)
    td = env.reset()
    steps = 0
    while steps < 60:
        out, td = _policy_step(env, td)
        steps += 1
        if bool(out["next", "done"]):
            break
    # at policy step i (demo index i), min(score[i-1-5 .. i-1+5]) turns 100 once i-6 >= 40
    assert steps == 40 + 6 - 20
    assert not bool(out["next", "demo_success"])


def test_success_when_demo_final_score_matched(demo):
    env = _env([demo], start=55, warmup=0, extra_coef=0.0)  # demo score 0: matched
    td = env.reset()
    out, _ = _policy_step(env, td)
    assert bool(out["next", "demo_success"])


def test_virtual_demo_is_an_ordinary_reset(demo):
    env = _env([demo], start=30, virtual=1.0)
    td = env.reset()
    assert int(td["demo_id"]) == VIRTUAL_DEMO and bool(td["loss_mask"])
    assert torch.equal(td["observation"], demo["observation"][0])


def test_bad_arguments(demo):
    with pytest.raises(ValueError, match="at least one"):
        BackwardStartTransform([], torch.zeros(0), torch.zeros(1))
    with pytest.raises(ValueError, match="entries"):
        BackwardStartTransform([demo], torch.zeros(2), torch.zeros(1))


def test_starts_are_restored_through_the_restore_transform(demo):
    # the snapshot of step 20 restored, then steps 20..23 replayed below the transforms
    env = _env([demo], start=23, warmup=0, extra_coef=0.0)
    restore = env.transform[0]
    calls = []
    replay = restore.replay
    restore.replay = lambda td, actions, index=0: (
        calls.append(len(actions)) or replay(td, actions, index)
    )
    td = env.reset()
    assert calls == [3]
    assert torch.equal(td["observation"], demo["observation"][23])
    # neither the reset output nor a rollout carries the snapshot
    data = env.rollout(5, auto_reset=False, tensordict=td)
    assert "sim_state" not in data.keys(True, True)


def test_a_stack_without_a_restore_transform_is_refused(demo):
    transform = BackwardStartTransform([demo], torch.tensor([30]), torch.tensor([0.0]))
    env = TransformedEnv(GymWrapper(FACTORY()), transform)
    with pytest.raises(TypeError, match="StateRestoreTransform before it"):
        env.reset()
