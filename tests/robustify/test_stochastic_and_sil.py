"""SIL actors, sticky actions / noise on policy steps only, and no-op starts (corridor)."""

import numpy as np
import pytest
import torch
from torchrl.envs import Compose, GymWrapper, TransformedEnv

from torchrl_goexplore.data import ArchiveTrajectory, replay_demonstration
from torchrl_goexplore.envs import StateRestoreTransform, StochasticActions
from torchrl_goexplore.envs.toy import CodeCorridorEnv
from torchrl_goexplore.robustify import VIRTUAL_DEMO, BackwardStartTransform, NoopStart

LENGTH = 12


def _corridor():
    return CodeCorridorEnv(length=LENGTH, num_actions=4, max_steps=200, code_seed=0)


@pytest.fixture(scope="module")
def demo():
    code = _corridor().code.copy()
    rewards = np.zeros(LENGTH)
    rewards[-1] = 1.0
    return replay_demonstration(
        _corridor, ArchiveTrajectory(code, rewards, 1.0), gamma=0.9, snapshot_every=1
    )


def _env(transforms):
    base = GymWrapper(_corridor(), categorical_action_encoding=True)
    return TransformedEnv(base, Compose(StateRestoreTransform(), *transforms))


def _start(demo, start, virtual=0.0, **kwargs):
    return BackwardStartTransform(
        [demo],
        torch.tensor([start]),
        torch.tensor([virtual]),
        spread=0,
        later_prob=0.0,
        **kwargs,
    )


def _run_episode(env, action_fn):
    td = env.reset()
    steps = []
    while True:
        td["action"] = torch.tensor(action_fn(td))
        out, td = env.step_and_maybe_reset(td)
        steps.append(out)
        if bool(out["next", "done"]):
            return torch.stack(steps)


def test_sil_actor_replays_a_segment_with_demo_actions_and_returns(demo):
    env = _env([_start(demo, 6, role="sil", sil_before=2, sil_after=3, return_scale=10.0)])
    wrong = lambda td: 3  # noqa: E731 - the policy's action is ignored by a SIL actor
    ep = _run_episode(env, wrong)
    assert len(ep) == 5  # steps 4 .. 8 (from start - 2 to start + 3)
    assert not ep["loss_mask"].any() and ep["sil_mask"].all()
    code = torch.as_tensor(_corridor().code)
    assert torch.equal(ep["demo_action"], code[4:9])
    assert torch.allclose(ep["demo_return"], 10.0 * demo["returns"][4:9].float())
    positions = ep["next", "observation"].argmax(-1)
    assert positions.tolist() == [5, 6, 7, 8, 9]  # the demo's actions were executed


def test_sil_actor_never_picks_the_virtual_demo(demo):
    t = _start(demo, 5, virtual=1.0, role="sil")
    env = _env([t])
    td = env.reset()
    assert int(td["demo_id"]) == 0


def test_training_env_writes_the_demo_action_beside_the_state(demo):
    env = _env([_start(demo, 6, warmup=2)])
    td = env.reset()
    assert int(td["demo_action"]) == int(_corridor().code[4])
    assert not bool(td["sil_mask"])


def test_sticky_actions_only_on_policy_steps(demo):
    # sticky_prob=1: once the policy acts, the env keeps executing the previous action
    env = _env([StochasticActions(sticky_prob=1.0), _start(demo, 6, warmup=6)])
    code = _corridor().code
    ep = _run_episode(env, lambda td: int((code[int(td["observation"].argmax())] + 1) % 4))
    positions = ep["next", "observation"].argmax(-1).tolist()
    assert positions[:6] == [1, 2, 3, 4, 5, 6]  # warm-up replay is exact
    # from the start point on, the last replayed action (code[5]) repeats forever
    executed = [code[5]] * (len(ep) - 6)
    pos = 6
    for a, p in zip(executed, positions[6:]):
        pos = pos + 1 if a == code[pos] else max(0, pos - 1)
        assert p == pos


def test_sticky_prob_zero_changes_nothing(demo):
    env = _env([StochasticActions(sticky_prob=0.0), _start(demo, 0)])
    code = _corridor().code
    ep = _run_episode(env, lambda td: int(code[int(td["observation"].argmax())]))
    assert ep["next", "observation"].argmax(-1).tolist() == list(range(1, LENGTH + 1))


def test_gaussian_noise_is_clipped_to_the_bounds():
    from torchrl.envs import GymEnv

    env = TransformedEnv(GymEnv("Pendulum-v1"), StochasticActions(0.0, noise_std=10.0, seed=0))
    env.reset()
    td = env.reset()
    td["action"] = torch.tensor([1.5])
    executed = env.transform._inv_call(td.clone())["action"]
    assert executed.abs().item() <= 2.0 and executed.item() != 1.5


def test_a_batch_draws_as_lone_envs_with_its_seeds():
    import gymnasium as gym
    from torchrl.envs import GymEnv

    from torchrl_goexplore.envs import BatchedGymEnv

    batch = TransformedEnv(
        BatchedGymEnv(lambda: gym.make("Pendulum-v1"), 2),
        StochasticActions([0.5, 0.0], noise_std=0.3, seed=[4, 7]),
    )
    lone = [
        TransformedEnv(GymEnv("Pendulum-v1"), StochasticActions(p, noise_std=0.3, seed=s))
        for p, s in ((0.5, 4), (0.0, 7))
    ]
    td = batch.reset()
    tds = [env.reset() for env in lone]
    for t in range(6):
        td["action"] = torch.full((2, 1), 0.1 * t)
        executed = batch.transform._inv_call(td.clone())["action"]
        for i, env in enumerate(lone):
            tds[i]["action"] = torch.full((1,), 0.1 * t)
            torch.testing.assert_close(
                executed[i], env.transform._inv_call(tds[i].clone())["action"]
            )


def test_noop_start_only_after_ordinary_resets(demo):
    # the corridor's action 0 is a no-op only where it is wrong; count the env's steps
    env = _env([_start(demo, 6, virtual=1.0), NoopStart(noop_max=5, seed=1)])
    counts = []
    for _ in range(20):
        env.reset()
        counts.append(env.base_env._env.unwrapped.elapsed_steps)
    assert max(counts) <= 5 and len(set(counts)) > 1
    env = _env([_start(demo, 6, virtual=0.0), NoopStart(noop_max=5, seed=1)])
    td = env.reset()
    assert int(td["demo_id"]) != VIRTUAL_DEMO
    assert env.base_env._env.unwrapped.elapsed_steps == 6  # restored, no no-ops


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(sticky_prob=1.5), "sticky_prob"),
        (dict(sticky_prob=[0.25, -0.1]), "sticky_prob"),
        (dict(noise_std=-1.0), "noise_std"),
    ],
)
def test_stochastic_actions_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        StochasticActions(**kwargs)


def test_bad_role(demo):
    with pytest.raises(ValueError, match="role"):
        _start(demo, 3, role="teacher")
    with pytest.raises(ValueError, match="noop_max"):
        NoopStart(-1)


def test_extra_steps_past_the_demo_end_keep_the_lag_test_defined(demo):
    flat = demo.clone()
    flat["score"].zero_()  # the demo's score is matched all along: no lag, only the budget
    env = _env([_start(flat, LENGTH - 1, extra_coef=3.0, lag_window=2)])
    code = _corridor().code
    for _ in range(5):  # wrong actions: the episode runs on past the demo's end
        ep = _run_episode(env, lambda td: int((code[0] + 1) % 4))
        assert bool(ep[-1]["next", "truncated"])
        assert len(ep) >= 2
