"""Fetch env factory for exploration: fixed goal, success reward, episode ends on success."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = [
    "FetchExploreEnvFactory",
    "FetchSuccessWrapper",
    "IndexedMujocoUtils",
    "MujocoRefreshWrapper",
    "is_robotics",
]


def is_robotics(env_id: str) -> bool:
    """Whether ``env_id`` names a gymnasium-robotics Fetch task."""
    return env_id.startswith("Fetch")


class MujocoRefreshWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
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
    (:class:`~torchrl_goexplore.envs.snapshot_backends.MujocoBackend` stores the stale quantities);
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
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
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


class IndexedMujocoUtils:
    """gymnasium-robotics' ``mujoco_utils`` with the name lookups of observations cached.

    A Fetch observation reads two sites and every robot joint by name, and each read looks
    the name up again (``mj_name2id``): about a fifth of a Fetch step goes there. This
    stands in for the module on one env (its ``_utils``), answers the same calls with the
    ids looked up once per model, and hands every other attribute to the module, so the
    observations are the same arrays, bit for bit.

    Args:
        utils: the ``gymnasium_robotics.utils.mujoco_utils`` module.

    Examples:
        >>> import gymnasium as gym, gymnasium_robotics, numpy as np
        >>> from gymnasium_robotics.utils import mujoco_utils
        >>> gym.register_envs(gymnasium_robotics)
        >>> a, b = gym.make("FetchPush-v4"), gym.make("FetchPush-v4")
        >>> b.unwrapped._utils = IndexedMujocoUtils(mujoco_utils)
        >>> oa, _ = a.reset(seed=0); ob, _ = b.reset(seed=0)
        >>> oa, *_ = a.step(np.ones(4)); ob, *_ = b.step(np.ones(4))
        >>> all(np.array_equal(oa[k], ob[k]) for k in oa)
        True
    """

    def __init__(self, utils: Any) -> None:
        self._utils = utils
        self._sites: dict[tuple[int, str], int] = {}
        self._joints: dict[tuple[int, tuple[str, ...]], tuple[np.ndarray, np.ndarray] | None] = {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self._utils, name)

    def _site(self, model: Any, name: str) -> int:
        key = (id(model), name)
        site = self._sites.get(key)
        if site is None:
            import mujoco

            site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
            if site == -1:
                raise KeyError(f"site {name!r} is not part of the model")
            self._sites[key] = site
        return site

    def get_site_xpos(self, model: Any, data: Any, name: str) -> np.ndarray:
        return data.site_xpos[self._site(model, name)]

    def get_site_xmat(self, model: Any, data: Any, name: str) -> np.ndarray:
        return data.site_xmat[self._site(model, name)].reshape(3, 3)

    def get_site_xvelp(self, model: Any, data: Any, name: str) -> np.ndarray:
        return self._utils.get_site_jacp(model, data, self._site(model, name)) @ data.qvel

    def get_site_xvelr(self, model: Any, data: Any, name: str) -> np.ndarray:
        return self._utils.get_site_jacr(model, data, self._site(model, name)) @ data.qvel

    def robot_get_obs(self, model: Any, data: Any, joint_names: Any) -> tuple[Any, Any]:
        key = (id(model), tuple(joint_names or ()))
        if key not in self._joints:
            self._joints[key] = self._robot_addresses(model, key[1])
        addresses = self._joints[key]
        if addresses is None:  # a joint of more than one coordinate: the module's way
            return self._utils.robot_get_obs(model, data, joint_names)
        qpos, qvel = addresses
        return np.squeeze(data.qpos[qpos]), np.squeeze(data.qvel[qvel])

    @staticmethod
    def _robot_addresses(model: Any, names: tuple[str, ...]) -> Any:
        import mujoco

        robot = [n for n in names if n.startswith("robot")]
        if not robot:
            return None
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot]
        one_dof = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
        if any(j == -1 or model.jnt_type[j] not in one_dof for j in ids):
            return None
        return model.jnt_qposadr[ids].copy(), model.jnt_dofadr[ids].copy()


class FetchSuccessWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Reward 1 and ``terminated=True`` when the object reaches the goal, else reward 0.

    Every reset uses the same ``seed``, so every env of a run shares one object start and
    one goal (the goal is fixed for the run). The info dict keeps ``is_success``.

    :class:`FetchExploreEnvFactory` wraps it around a :class:`MujocoRefreshWrapper`, so
    that actions move the gripper from its current pose and snapshots stay small.
    """

    def __init__(self, env: gym.Env, seed: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, seed=seed)
        gym.Wrapper.__init__(self, env)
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
        u = env.unwrapped
        u._utils = IndexedMujocoUtils(u._utils)  # the same observations, fewer name lookups
        return FetchSuccessWrapper(MujocoRefreshWrapper(env), self.seed)
