"""Atari env factories for exploration (deterministic) and evaluation (sticky actions, no-ops).

Exploration restores states and replays trajectories, so it needs a deterministic emulator:
``repeat_action_probability=0.0`` and ``frameskip=4`` (``GymEnv("ALE/...-v5")`` defaults to
sticky actions 0.25, which make restored replays diverge). Policy-based Go-Explore restores
nothing but replays executed actions (its SIL actors), so it needs the same emulator, with
the screen for the policy and the RAM for the domain cells (:class:`PolicyExploreGymFactory`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = [
    "AtariExploreEnvFactory",
    "EndOnLifeLoss",
    "PixelsAndRam",
    "PolicyExploreGymFactory",
    "check_atari_id",
    "is_atari",
    "frames_per_step",
    "make_atari",
    "sticky_action_prob",
]

_OBS_TYPES = ("ram", "rgb", "grayscale")


def is_atari(env_id: str) -> bool:
    """Whether ``env_id`` names an ALE game (``"ALE/MontezumaRevenge-v5"``)."""
    return env_id.startswith("ALE/")


def check_atari_id(env_id: str) -> None:
    """Refuses an ALE id that ale-py does not register, before any emulator is made.

    Raises:
        ValueError: naming the id and what gymnasium says of it.

    Examples:
        >>> check_atari_id("ALE/Pong-v5")
        >>> check_atari_id("ALE/NoSuchGame-v5")
        Traceback (most recent call last):
        ...
        ValueError: unknown ALE env_id 'ALE/NoSuchGame-v5': Environment `NoSuchGame` doesn't ...
    """
    import ale_py

    gym.register_envs(ale_py)
    try:
        gym.spec(env_id)
    except gym.error.Error as err:
        raise ValueError(f"unknown ALE env_id {env_id!r}: {err}") from None


def make_atari(
    env_id: str,
    *,
    obs_type: str = "ram",
    frameskip: int = 4,
    repeat_action_probability: float = 0.0,
    full_action_space: bool = False,
    max_num_frames_per_episode: int | None = None,
) -> gym.Env:
    """Builds an ale-py ``AtariEnv`` without gymnasium's checker wrappers.

    Examples:
        >>> env = make_atari("ALE/MontezumaRevenge-v5")
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape, info["lives"]
        ((128,), 6)
    """
    import ale_py

    gym.register_envs(ale_py)
    if not is_atari(env_id):
        raise ValueError(f"env_id must name an ALE game such as 'ALE/Pong-v5', got {env_id!r}")
    if obs_type not in _OBS_TYPES:
        raise ValueError(f"obs_type must be one of {_OBS_TYPES}, got {obs_type!r}")
    if frameskip < 1:
        raise ValueError(f"frameskip must be >= 1, got {frameskip}")
    if not 0.0 <= repeat_action_probability <= 1.0:
        raise ValueError(
            f"repeat_action_probability must be in [0, 1], got {repeat_action_probability}"
        )
    kwargs = dict(
        obs_type=obs_type,
        frameskip=frameskip,
        repeat_action_probability=repeat_action_probability,
        full_action_space=full_action_space,
    )
    if max_num_frames_per_episode is not None:
        kwargs["max_num_frames_per_episode"] = max_num_frames_per_episode
    try:
        env = gym.make(env_id, disable_env_checker=True, **kwargs)
    except gym.error.Error as err:
        raise ValueError(f"unknown ALE env_id {env_id!r}: {err}") from err
    return env.unwrapped


class EndOnLifeLoss(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Ends the episode (``terminated=True``) when a life is lost.

    During exploration a state that is about to die is a poor cell to return to; ending the
    episode on the first death sends those transitions to the end-of-episode cell.
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        self._ale = env.unwrapped.ale

    def step(self, action):
        lives = self._ale.lives()
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._ale.lives() < lives:
            terminated = True
        return obs, reward, terminated, truncated, info


@dataclass
class AtariExploreEnvFactory:
    """Picklable factory of Atari envs (for worker processes); deterministic unless
    ``repeat_action_probability`` (ALE's sticky actions, for evaluation) is set."""

    env_id: str
    obs_type: str = "ram"
    frameskip: int = 4
    max_num_frames_per_episode: int | None = None
    end_on_life_loss: bool = True
    repeat_action_probability: float = 0.0

    def __call__(self) -> gym.Env:
        env = make_atari(
            self.env_id,
            obs_type=self.obs_type,
            frameskip=self.frameskip,
            repeat_action_probability=self.repeat_action_probability,
            max_num_frames_per_episode=self.max_num_frames_per_episode,
        )
        return EndOnLifeLoss(env) if self.end_on_life_loss else env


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
    """Picklable factory of the gymnasium env of an Atari goal env (policy-based
    Go-Explore): deterministic ALE, frame skip 4, ``pixels`` and ``ram``, and
    (``end_on_death``) the end of the episode at the first lost life (SI 19: Montezuma's
    Revenge).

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


def sticky_action_prob(env: Any) -> float:
    """The probability that the gymnasium ``env``'s emulator repeats the previous action
    (ALE's ``repeat_action_probability``); 0 for an env that is not an ALE game.

    Examples:
        >>> sticky_action_prob(make_atari("ALE/Pong-v5"))
        0.0
        >>> sticky_action_prob(make_atari("ALE/Pong-v5", repeat_action_probability=0.25))
        0.25
    """
    ale = getattr(getattr(env, "unwrapped", None), "ale", None)
    if ale is None:
        return 0.0
    return float(ale.getFloat("repeat_action_probability"))


def frames_per_step(env: Any) -> int:
    """The emulator frames one step of the gymnasium ``env`` advances: ALE's frame skip
    (the frames the paper counts), 1 for an env that is not an ALE game.

    Raises:
        ValueError: an ALE env with a random frame skip (a range), whose frames per step
            vary.

    Examples:
        >>> frames_per_step(make_atari("ALE/Pong-v5"))
        4
        >>> frames_per_step(make_atari("ALE/Pong-v5", frameskip=1))
        1
    """
    unwrapped = getattr(env, "unwrapped", None)
    if getattr(unwrapped, "ale", None) is None:
        return 1
    skip = getattr(unwrapped, "_frameskip", 1)
    if not isinstance(skip, int):
        raise ValueError(
            f"the ALE env skips a random number of frames ({skip}): give frames_per_step"
        )
    return skip
