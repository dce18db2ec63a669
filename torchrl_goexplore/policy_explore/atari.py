"""The Atari games of policy-based Go-Explore: frames for the policy, RAM for the cells.

The policy reads the screen and the domain cells read the console RAM, so the gymnasium env
returns both (:class:`PixelsAndRam`: ``pixels`` and ``ram``). Nothing is restored: the
emulator is ALE's deterministic one (``repeat_action_probability=0``, frame skip 4) and the
sticky actions of SI 10 come from
:class:`~torchrl_goexplore.envs.actions.StochasticActions`, which the goal env puts
in front of it, so the action executed on every step is known and a stored trajectory of
executed actions replays exactly (the SIL actors,
:mod:`~torchrl_goexplore.policy_explore.sil`).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from torchrl_goexplore.cells.packed import PackedCells
from torchrl_goexplore.envs.atari import EndOnLifeLoss, make_atari
from torchrl_goexplore.tasks import get_task, task_names

__all__ = ["PixelsAndRam", "PolicyExploreGymFactory", "goal_task_names", "make_cells"]


class PixelsAndRam(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Observations ``{"pixels": RGB frame, "ram": console RAM}`` of an RGB ALE env.

    Examples:
        >>> env = PixelsAndRam(make_atari("ALE/MontezumaRevenge-v5", obs_type="rgb"))
        >>> obs, _ = env.reset(seed=0)
        >>> obs["pixels"].shape, obs["ram"].shape
        ((210, 160, 3), (128,))
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.ObservationWrapper.__init__(self, env)
        if getattr(env.unwrapped, "_obs_type", "rgb") != "rgb":
            raise ValueError("PixelsAndRam wraps an ALE env with obs_type='rgb'")
        self._ale = env.unwrapped.ale
        self.observation_space = gym.spaces.Dict(
            {
                "pixels": env.observation_space,
                "ram": gym.spaces.Box(0, 255, shape=(128,), dtype=np.uint8),
            }
        )

    def observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        return {"pixels": observation, "ram": self._ale.getRAM().copy()}


@dataclass
class PolicyExploreGymFactory:
    """Picklable factory of the gymnasium env of a goal env: deterministic ALE, frame skip
    4, ``pixels`` and ``ram``, and (``end_on_death``) the end of the episode at the first
    lost life (SI 19: Montezuma's Revenge).

    Examples:
        >>> env = PolicyExploreGymFactory("ALE/MontezumaRevenge-v5")()
        >>> sorted(env.observation_space.spaces)
        ['pixels', 'ram']
    """

    env_id: str
    end_on_death: bool = True
    frameskip: int = 4

    def __call__(self) -> gym.Env:
        env: gym.Env = PixelsAndRam(
            make_atari(self.env_id, obs_type="rgb", frameskip=self.frameskip)
        )
        return EndOnLifeLoss(env) if self.end_on_death else env


def goal_task_names() -> tuple[str, ...]:
    """The tasks policy-based Go-Explore runs on (their cells encode goals and know their
    grid neighbours)."""
    return tuple(n for n in task_names() if "policy_explore" in get_task(n).systems)


def make_cells(kind: str, env_id: str | None = None) -> PackedCells:
    """The goal cells of task ``kind`` (one of :func:`goal_task_names`), reading ``ram``.

    Raises:
        ValueError: an unknown ``kind``, or cells that do not know ``env_id``'s game.

    Examples:
        >>> make_cells("montezuma").one_hot_size
        81
    """
    if kind not in goal_task_names():
        raise ValueError(f"cells must be one of {goal_task_names()}, got {kind!r}")
    task = get_task(kind)
    if env_id is not None:
        task.check_env(env_id)
    return task.goal_cells()
