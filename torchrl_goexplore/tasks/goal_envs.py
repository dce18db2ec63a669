"""What the tasks on gymnasium-robotics goal envs share (Fetch, the mazes): dict
observations (``observation``, ``achieved_goal``, ``desired_goal``) concatenated into the
network's input, the robustification and goal-conditioned networks on it, the success that
ends an episode."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.envs import CatTensors, ClipTransform, DoubleToFloat, ObservationNorm, Transform

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.tasks.base import TaskError

__all__ = [
    "VECTOR_GOAL_DEFAULTS",
    "check_vector_goal_settings",
    "goal_success_progress",
    "gaussian_goal_networks",
    "goal_env_inputs",
    "goal_env_networks",
    "goal_env_states",
    "success_summary",
    "vector_goal_inputs",
]


def goal_env_inputs(keys: tuple[str, ...], settings: Any) -> list[Transform]:
    """The network input of a goal env: the entries ``keys`` concatenated into
    ``"observation_vector"``, standardised and clipped when ``settings`` (a
    :class:`~torchrl_goexplore.robustify.RobustifyTask`) holds ``obs_loc`` / ``obs_scale``."""
    transforms: list[Transform] = [
        DoubleToFloat(),
        CatTensors(list(keys), "observation_vector", del_keys=False),
    ]
    if settings.obs_loc is not None:
        key = ["observation_vector"]
        transforms += [
            ObservationNorm(
                loc=torch.tensor(settings.obs_loc),
                scale=torch.tensor(settings.obs_scale),
                in_keys=key,
                standard_normal=True,
            ),
            ClipTransform(in_keys=key, low=-settings.obs_clip, high=settings.obs_clip),
        ]
    return transforms


def goal_env_networks(
    settings: Any, obs_dim: int, action_dim: int
) -> tuple[nn.Module, nn.Module, list[Transform]]:
    """``(actor, critic, primers)`` of a goal env's robustification, reading
    ``"observation_vector"``: the paper's MLP-GRU towers
    (:func:`~torchrl_goexplore.modules.make_fetch_actor_critic`), or with
    ``settings.network == "mlp"`` the feed-forward MLPs of ``settings.hidden`` units (64)
    of TorchRL's MuJoCo PPO (:func:`~torchrl_goexplore.modules.make_mlp_gaussian_actor_critic`),
    which need no recurrent state."""
    from torchrl_goexplore.modules.policies import (
        make_fetch_actor_critic,
        make_mlp_gaussian_actor_critic,
    )

    if settings.network == "mlp":
        hidden = settings.hidden or 64
        actor, critic = make_mlp_gaussian_actor_critic(
            obs_dim, action_dim, hidden, init_scale=settings.init_scale
        )
        return actor, critic, []
    actor, critic, grus = make_fetch_actor_critic(
        obs_dim, action_dim, init_scale=settings.init_scale
    )
    return actor, critic, [g.make_tensordict_primer() for g in grus]


def success_summary(archive: Archive, milestones: list[Any]) -> dict[str, Any]:
    """The summary entries of a task whose success is a score of 1 that ends the episode
    (Fetch, the mazes): whether an episode succeeded, how many did, the first one's length
    and the steps at which it was found."""
    done = archive.cells == DONE_CELL
    success = bool(done.any() and archive.score[done].max() >= 1)
    out: dict[str, Any] = {
        "success": success,
        "successful_trajectories": int(len(archive.finished["entry"])),
    }
    if success:
        out["success_length"] = int(archive.length[archive.row(DONE_CELL)])
        out["success_found_at_steps"] = next(frames for frames, score in milestones if score >= 1)
    return out


def check_vector_goal_settings(config: Any, task: str) -> None:
    """Refuses the Atari settings of a policy-based run (frames, frame skip, conv widths,
    lives) set away from their defaults on a task with vector observations, which reads
    none of them.

    Raises:
        ValueError: naming the setting, its default and the task.
    """
    import dataclasses

    defaults = {f.name: f.default for f in dataclasses.fields(config)}
    for name in ("frame_stack", "grey", "frameskip", "widths", "end_on_death"):
        if getattr(config, name) != defaults[name]:
            raise ValueError(
                f"{name} applies to Atari tasks only (its default: {defaults[name]!r}), "
                f"got {getattr(config, name)!r} for cells {task!r}"
            )


def vector_goal_inputs(keys: tuple[str, ...]) -> list[Transform]:
    """``observation_vector`` of a policy-based run: the entries ``keys`` concatenated, in
    ``float32``. The entries themselves stay as the env wrote them (``float64``), so the
    goal transforms and the archive compute the cells from the same values."""
    return [
        CatTensors(list(keys), "observation_vector", del_keys=False),
        DoubleToFloat(in_keys=["observation_vector"]),
    ]


def gaussian_goal_networks(
    env: gym.Env, keys: tuple[str, ...], goal_size: int, hidden: int, env_id: str
) -> tuple[nn.Module, nn.Module, nn.Module]:
    """The goal-conditioned MLP-GRU with a tanh-Gaussian policy on the action bounds
    (:func:`~torchrl_goexplore.modules.goal_policy.make_goal_conditioned_gaussian_actor_critic`)
    for ``env``, whose network input is the entries ``keys`` (:func:`vector_goal_inputs`).

    Raises:
        TaskError: action bounds that differ between dimensions.
    """
    from torchrl_goexplore.modules.goal_policy import (
        make_goal_conditioned_gaussian_actor_critic,
    )

    obs_dim = sum(env.observation_space[k].shape[0] for k in keys)
    actions = env.action_space
    low, high = np.unique(actions.low), np.unique(actions.high)
    if len(low) != 1 or len(high) != 1:
        raise TaskError(f"{env_id}: one action bound for every dimension expected")
    return make_goal_conditioned_gaussian_actor_critic(
        obs_dim,
        int(actions.shape[0]),
        goal_size,
        hidden=hidden,
        low=float(low[0]),
        high=float(high[0]),
    )


def goal_env_states(keys: tuple[str, ...], demos: list[TensorDictBase]) -> torch.Tensor:
    """The concatenated ``keys`` of every demonstration state, ``float64 [N, D]`` (the
    statistics that standardise :func:`goal_env_inputs`)."""
    return torch.cat([torch.cat([d[k] for k in keys], -1).double() for d in demos])


#: Policy-based settings for a robot task of a few hundred steps an episode (Fetch's 300
#: steps of 0.04 s, a maze's 300-800), where the Atari defaults count thousands of frames:
#: an MLP-GRU of 256, 50 actions past a stored segment's length without a sub-goal and 100
#: steps without a new cell before an episode ends, a new exploration goal after 30 steps,
#: random actions held a mean of 10 steps.
VECTOR_GOAL_DEFAULTS: dict[str, Any] = {
    "hidden": 256,
    "return_patience": 50,
    "explore_patience": 100,
    "explore_horizon": 30,
    "hold_mean": 10.0,
}


def goal_success_progress(archive: Any) -> dict[str, Any]:
    """``success`` (an episode ended with the success reward: the end-of-episode cell of a
    policy archive scores 1) and ``success_found_at`` (its frames; ``None`` before)."""
    done = archive.cells == DONE_CELL
    success = bool(done.any() and archive.score[done].max() >= 1)
    return {
        "success": success,
        "success_found_at": int(archive.found_at[done][0]) if success else None,
    }
