"""Fetch env factory for exploration: fixed goal, success reward, episode ends on success."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = [
    "FetchExploreEnvFactory",
    "FetchSuccessWrapper",
    "MujocoRefreshWrapper",
    "is_robotics",
]


def is_robotics(env_id: str) -> bool:
    """Whether ``env_id`` names a gymnasium-robotics Fetch task."""
    return env_id.startswith("Fetch")


class MujocoRefreshWrapper(gym.Wrapper):
    """Recomputes MuJoCo's derived quantities (``mj_forward``) after every step.

    ``mj_step`` leaves position-dependent quantities (body and site positions, velocities of
    frames) as they were before its last integration. gymnasium-robotics Fetch reads body
    positions in its mocap action code, so without this wrapper each action is applied
    relative to the gripper pose of one integration before; behind it, relative to the
    current pose.

    On gymnasium-robotics envs the refresh runs in the env's ``_step_callback``, which they
    call after the simulation and before reading the observation, so the observation is
    read once, from the refreshed data; other MuJoCo envs are refreshed after their step
    and their observation read again (``env.unwrapped._get_obs()``).

    Restores are exact with or without it
    (:class:`~torchrl_goexplore.envs.snapshot.MujocoBackend` stores the stale quantities);
    behind it a Fetch snapshot is smaller (about 0.7 kB instead of 9.7 kB for
    FetchPickAndPlace, compressed), since every derived quantity, the contact forces of
    ``mj_rnePostConstraint`` included, is then that of the current state. The refresh
    costs one ``mj_forward`` and one ``mj_rnePostConstraint`` a step.

    Examples:
        >>> import gymnasium as gym, gymnasium_robotics
        >>> gym.register_envs(gymnasium_robotics)
        >>> env = MujocoRefreshWrapper(gym.make("FetchReach-v4"))
        >>> _ = env.reset(seed=0)
        >>> obs, *_ = env.step(env.action_space.sample())
        >>> sorted(obs)
        ['achieved_goal', 'desired_goal', 'observation']
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        u = env.unwrapped
        callback = getattr(u, "_step_callback", None)
        self._in_callback = callable(callback)
        if self._in_callback:
            # an attribute of this env instance: other envs of the class are untouched
            u._step_callback = _refreshing(callback, u)

    def step(self, action):
        if self._in_callback:
            return self.env.step(action)
        import mujoco

        _, reward, terminated, truncated, info = self.env.step(action)
        u = self.env.unwrapped
        mujoco.mj_forward(u.model, u.data)
        mujoco.mj_rnePostConstraint(u.model, u.data)
        return u._get_obs(), reward, terminated, truncated, info


def _refreshing(callback: Any, env: Any) -> Any:
    """``callback`` followed by ``mj_forward`` on ``env``'s model and data."""
    import mujoco

    def step_callback() -> None:
        callback()
        mujoco.mj_forward(env.model, env.data)
        # also the contact forces and accelerations, which nothing here reads: then every
        # derived quantity is that of a recomputation, and snapshots need store none
        mujoco.mj_rnePostConstraint(env.model, env.data)

    return step_callback


class FetchSuccessWrapper(gym.Wrapper):
    """Reward 1 and ``terminated=True`` when the object reaches the goal, else reward 0.

    Every reset uses the same ``seed``, so every env of a run shares one object start and
    one goal (the goal is fixed for the run). The info dict keeps ``is_success``.

    :class:`FetchExploreEnvFactory` wraps it around a :class:`MujocoRefreshWrapper`, so
    that actions move the gripper from its current pose and snapshots stay small.
    """

    def __init__(self, env: gym.Env, seed: int) -> None:
        super().__init__(env)
        self.fixed_seed = seed

    def reset(self, *, seed=None, options=None):
        return self.env.reset(seed=self.fixed_seed, options=options)

    def step(self, action):
        obs, _, _, truncated, info = self.env.step(np.asarray(action, dtype=np.float64))
        # the robotics env's step has just computed it from the same observation and goal
        success = bool(info["is_success"] > 0.5)
        info["is_success"] = float(success)
        return obs, float(success), success, truncated, info


@dataclass
class FetchExploreEnvFactory:
    """Picklable factory of Fetch envs for exploration.

    Attributes:
        env_id: a gymnasium-robotics Fetch id (``"FetchPickAndPlace-v4"``).
        seed: the reset seed that fixes object start and goal for the run.
        max_episode_steps: time limit of an exploration episode.

    Examples:
        >>> env = FetchExploreEnvFactory("FetchPickAndPlace-v4", seed=0)()
        >>> obs, _ = env.reset()
        >>> sorted(obs)
        ['achieved_goal', 'desired_goal', 'observation']
    """

    env_id: str = "FetchPickAndPlace-v4"
    seed: int = 0
    max_episode_steps: int = 300

    def __call__(self) -> gym.Env:
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
        if not is_robotics(self.env_id):
            raise ValueError(f"env_id must name a Fetch task, got {self.env_id!r}")
        env = gym.make(
            self.env_id, max_episode_steps=self.max_episode_steps, disable_env_checker=True
        )
        return FetchSuccessWrapper(MujocoRefreshWrapper(env), self.seed)
