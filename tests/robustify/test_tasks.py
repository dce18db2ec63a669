"""RobustifyTask: envs, observation pipelines, networks, defaults; DownsampleFrames."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import Compose, GymWrapper, InitTracker, TransformedEnv

from torchrl_goexplore.envs import DownsampleFrames
from torchrl_goexplore.envs.frames import _grey_torch
from torchrl_goexplore.robustify import RobustifyTask


def test_downsample_frames_rgb_and_grey():
    frames = torch.randint(0, 256, (2, 210, 160, 3), dtype=torch.uint8)
    rgb = DownsampleFrames()._apply_transform(frames)
    assert rgb.shape == (2, 3, 105, 80) and torch.equal(rgb[1, 2], frames[1, ::2, ::2, 2])
    grey = DownsampleFrames(grey=True)._apply_transform(frames)
    assert grey.shape == (2, 1, 105, 80) and grey.dtype == torch.uint8
    expected = frames[0, ::2, ::2].float().mean(-1).round().to(torch.uint8)
    assert torch.equal(grey[0, 0], expected)


def test_grey_frames_are_the_rounded_mean_of_every_colour():
    v = torch.arange(256, dtype=torch.uint8)
    r, g = torch.meshgrid(v, v, indexing="ij")
    for b in range(0, 256, 5):  # every red and green value beside a sweep of blues
        rgb = torch.stack([r, g, torch.full_like(r, b)], -1)  # [256, 256, 3]
        frames = rgb.repeat_interleave(2, 0).repeat_interleave(2, 1)  # every other pixel: rgb
        grey = DownsampleFrames(grey=True)._apply_transform(frames)
        expected = rgb.float().mean(-1).round().to(torch.uint8)
        assert torch.equal(grey[0], expected)
        # the torch form, used for frames off the CPU
        assert torch.equal(_grey_torch(rgb), expected)


@pytest.mark.parametrize("grey, channels", [(False, 12), (True, 4)])
def test_atari_pipeline_feeds_the_network(grey, channels):
    task = RobustifyTask("downscaled", "ALE/Pong-v5", hidden=32, widths=(8, 8, 8), grey=grey)
    actor, critic, primers = task.make_networks()
    env = TransformedEnv(
        GymWrapper(task.gym_env(), categorical_action_encoding=True),
        Compose(*task.obs_transforms(), *primers),
    )
    env.append_transform(InitTracker())
    td = env.reset()
    assert td["pixels"].shape == (channels, 105, 80)
    td = actor(td)
    assert critic(td.exclude("features"))["state_value"].shape == (1,)
    env.rollout(3, actor)


def test_fetch_pipeline_concatenates_observation_and_goal():
    task = RobustifyTask("fetch", "FetchPickAndPlace-v4", seed=1)
    actor, critic, primers = task.make_networks()
    env = TransformedEnv(GymWrapper(task.gym_env()), Compose(*task.obs_transforms(), *primers))
    td = env.reset()
    assert td["observation_vector"].shape == (28,)
    assert task.defaults()["gamma"] == 0.99 and task.defaults()["noise_std"] == 0.05


def test_from_exploration_config_takes_the_runs_task():
    pitfall = {"env": "ALE/Pitfall-v5", "cells": "pitfall"}
    assert RobustifyTask.from_exploration_config(pitfall).task == "pitfall"
    config = {"env": "FetchPickAndPlace-v4", "cells": "fetch", "seed": 2}
    fetch = RobustifyTask.from_exploration_config(config)
    assert fetch.task == "fetch" and fetch.seed == 2
    corridor = RobustifyTask.from_exploration_config(
        {"env": "corridor", "cells": "corridor", "corridor": {"length": 3}}
    )
    assert corridor.gym_env().length == 3
    pong = {"env": "ALE/Pong-v5", "cells": "downscaled"}
    over = RobustifyTask.from_exploration_config(pong, env_id="ALE/Breakout-v5")
    assert over.env_id == "ALE/Breakout-v5"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(task="chess", env_id="x"), "unknown task 'chess'"),
        (dict(task="downscaled", env_id="CartPole-v1"), "ALE"),
        (dict(task="montezuma", env_id="ALE/Pong-v5"), "MontezumaCells"),
        (dict(task="fetch", env_id="ALE/Pong-v5"), "Fetch"),
        (dict(task="fetch", env_id="FetchPickAndPlace-v4", init_scale=-1.0), "init_scale"),
        (dict(task="downscaled", env_id="ALE/Pong-v5", init_scale=0.5), "fetch tasks only"),
        (dict(task="downscaled", env_id="ALE/Pong-v5", network="mlp"), "fetch and maze tasks"),
        (dict(task="fetch", env_id="FetchPickAndPlace-v4", network="lstm"), "network must be one"),
    ],
)
def test_bad_tasks(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RobustifyTask(**kwargs)
    with pytest.raises(ValueError, match="no robustification task"):
        RobustifyTask.from_exploration_config({"env": "CartPole-v1"})


def test_atari_evaluation_env_has_sticky_actions():
    task = RobustifyTask("downscaled", "ALE/Pong-v5")
    train, evaluation = task.gym_env(), task.gym_env(evaluation=True)
    get = lambda e: e.unwrapped.ale.getFloat("repeat_action_probability")  # noqa: E731
    assert get(train) == 0.0 and get(evaluation) == pytest.approx(0.25)


def test_conv_dtype_reaches_the_network_and_is_checked():
    task = RobustifyTask(
        "downscaled", "ALE/Pong-v5", hidden=16, widths=(4, 4, 4), conv_dtype="bfloat16"
    )
    actor, _, _ = task.make_networks()
    torsos = [m for m in actor.modules() if type(m).__name__ == "AtariTorso"]
    assert torsos and torsos[0].conv_dtype == torch.bfloat16
    assert RobustifyTask(**task.to_dict()).conv_dtype == "bfloat16"
    with pytest.raises(ValueError, match="conv_dtype"):
        RobustifyTask("downscaled", "ALE/Pong-v5", conv_dtype="float16")


def test_init_scale_reaches_the_fetch_policy():
    task = RobustifyTask("fetch", "FetchPickAndPlace-v4", init_scale=0.25)
    actor, _, _ = task.make_networks()
    extractors = [m for m in actor.modules() if type(m).__name__ == "NormalParamExtractor"]
    assert extractors and float(extractors[0].scale_mapping(torch.zeros(1))) == pytest.approx(0.25)
    assert RobustifyTask(**task.to_dict()).init_scale == 0.25


def _fetch_demo(steps: int, offset: float) -> TensorDict:

    obs = torch.arange(steps * 25, dtype=torch.float64).reshape(steps, 25) / 100 + offset
    goal = torch.tensor([1.4, 0.8, 0.4], dtype=torch.float64).expand(steps, 3)
    return TensorDict({"observation": obs, "desired_goal": goal}, [steps])


def test_fetch_observation_norm_standardises_the_demo_inputs():
    task = RobustifyTask("fetch", "FetchPickAndPlace-v4", seed=1)
    demos = [_fetch_demo(7, 0.0), _fetch_demo(5, 1.0)]
    normed = task.with_observation_norm(demos, min_std=1e-3)
    assert task.obs_loc is None and len(normed.obs_loc) == len(normed.obs_scale) == 28
    inputs = torch.cat([torch.cat([d["observation"], d["desired_goal"]], -1) for d in demos])
    assert torch.allclose(torch.tensor(normed.obs_loc, dtype=torch.float64), inputs.mean(0))
    assert normed.obs_scale[-1] == 1e-3  # the constant goal: floored std
    norm, clip = normed.obs_transforms()[-2:]
    out = clip(norm(TensorDict({"observation_vector": inputs.float()}, [12])))
    x = out["observation_vector"]
    assert torch.allclose(x[:, :25].mean(0), torch.zeros(25), atol=1e-4)
    assert torch.allclose(x[:, :25].std(0, correction=0), torch.ones(25), atol=1e-4)
    assert torch.equal(x[:, 25:], torch.zeros(12, 3))
    far = clip(norm(TensorDict({"observation_vector": inputs[:1].float() + 100}, [1])))
    assert far["observation_vector"].max() == normed.obs_clip
    again = RobustifyTask(**normed.to_dict())  # checkpoints store the statistics
    assert again.obs_loc == normed.obs_loc and again.obs_scale == normed.obs_scale


def test_fetch_env_with_observation_norm_feeds_the_network():
    task = RobustifyTask("fetch", "FetchPickAndPlace-v4", seed=1)
    task = task.with_observation_norm([_fetch_demo(6, 0.5)])
    actor, _, primers = task.make_networks()
    transforms = Compose(*task.obs_transforms(), InitTracker(), *primers)
    td = TransformedEnv(GymWrapper(task.gym_env()), transforms).rollout(3, actor)
    assert td["observation_vector"].abs().max() <= task.obs_clip


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(obs_loc=(0.0,)), "together"),
        (dict(obs_loc=(0.0, 1.0), obs_scale=(1.0,)), "same length"),
        (dict(obs_loc=(0.0,), obs_scale=(0.0,)), "obs_scale"),
        (dict(obs_loc=(0.0,), obs_scale=(1.0,), obs_clip=0.0), "obs_clip"),
    ],
)
def test_bad_observation_norm_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RobustifyTask("fetch", "FetchPickAndPlace-v4", **kwargs)
    with pytest.raises(ValueError, match="fetch"):
        RobustifyTask("corridor", "corridor").with_observation_norm([_fetch_demo(2, 0.0)])


def test_the_feed_forward_network_reaches_the_fetch_task_and_needs_no_recurrent_state():
    task = RobustifyTask("fetch", "FetchPickAndPlace-v4", network="mlp", init_scale=0.5)
    actor, critic, primers = task.make_networks()
    assert primers == []
    linears = [m for m in actor.modules() if isinstance(m, torch.nn.Linear)]
    assert linears[0].in_features == 28 and linears[0].out_features == 64
    assert not any(isinstance(m, torch.nn.GRU) for m in critic.modules())
    wide = RobustifyTask("fetch", "FetchPickAndPlace-v4", network="mlp", hidden=32)
    assert [m for m in wide.make_networks()[0].modules() if isinstance(m, torch.nn.Linear)][
        0
    ].out_features == 32
    assert RobustifyTask(**task.to_dict()).network == "mlp"
