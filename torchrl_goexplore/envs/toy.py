"""A small deterministic sparse-reward task for fast end-to-end checks of the whole pipeline.

:class:`CodeCorridorEnv` is a corridor of ``length`` positions. Each position has one correct
action out of ``num_actions`` (a fixed code drawn from ``code_seed``); the correct action
moves one step forward, any other moves one step back (never below 0). Reaching the end
pays 1 and ends the episode; ``max_steps`` truncates it. A random policy drifts backwards
(it advances with probability ``1 / num_actions``), so plain PPO almost never sees the
reward, while one demonstration (the code) and a backward curriculum solve it. A policy that
plays the code still succeeds under sticky actions, since a wrong step can be made up.

The env serialises its own state
(:class:`~torchrl_goexplore.envs.snapshot_backends.ProtocolBackend`), so it exercises the
generic snapshot fallback. :class:`CorridorCells` is its cell representation (the position).
"""

from __future__ import annotations

import struct
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from torchrl_goexplore.cells.base import CellRepresentation

__all__ = ["CodeCorridorEnv", "CorridorCells"]


class CodeCorridorEnv(gym.Env):
    """A corridor that opens to one code of actions, one-hot position observations.

    Args:
        length: number of correct actions needed (positions ``0 .. length``).
        num_actions: size of the discrete action space.
        max_steps: steps before truncation (default ``4 * length``).
        code_seed: seed of the code (fixed for the env's life; the reset seed does not
            change it, so the task is deterministic).

    Examples:
        >>> env = CodeCorridorEnv(length=3, num_actions=2, code_seed=0)
        >>> obs, _ = env.reset(seed=0)
        >>> for a in env.code:
        ...     obs, reward, terminated, truncated, _ = env.step(int(a))
        >>> reward, terminated, int(obs.argmax())
        (1.0, True, 3)
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        length: int = 20,
        num_actions: int = 4,
        max_steps: int | None = None,
        code_seed: int = 0,
    ) -> None:
        if length < 1:
            raise ValueError(f"length must be >= 1, got {length}")
        if num_actions < 2:
            raise ValueError(f"num_actions must be >= 2, got {num_actions}")
        self.length, self.num_actions = length, num_actions
        self.max_steps = max_steps if max_steps is not None else 4 * length
        if self.max_steps < length:
            raise ValueError(f"max_steps must be >= length ({length}), got {self.max_steps}")
        self.code = np.random.default_rng(code_seed).integers(num_actions, size=length)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (length + 1,), np.float32)
        self.action_space = gym.spaces.Discrete(num_actions)
        self.position, self.elapsed_steps = 0, 0

    def sim_observation(self) -> np.ndarray:
        """The one-hot position."""
        obs = np.zeros(self.length + 1, dtype=np.float32)
        obs[self.position] = 1.0
        return obs

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Back to position 0 (the code does not change)."""
        super().reset(seed=seed)
        self.position, self.elapsed_steps = 0, 0
        return self.sim_observation(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One step forward on the correct action, one back otherwise."""
        action = int(np.asarray(action).reshape(-1)[0]) if np.ndim(action) else int(action)
        if not 0 <= action < self.num_actions:
            raise ValueError(f"action must be in 0..{self.num_actions - 1}, got {action}")
        if action == self.code[self.position]:
            self.position += 1
        else:
            self.position = max(0, self.position - 1)
        self.elapsed_steps += 1
        terminated = self.position == self.length
        truncated = not terminated and self.elapsed_steps >= self.max_steps
        return self.sim_observation(), float(terminated), terminated, truncated, {}

    # -- the generic snapshot protocol ---------------------------------------------
    def get_sim_state(self) -> bytes:
        """Position and step counter (the generic snapshot protocol)."""
        return struct.pack("<ii", self.position, self.elapsed_steps)

    def set_sim_state(self, payload: bytes) -> np.ndarray:
        """Restores :meth:`get_sim_state` and returns the observation."""
        self.position, self.elapsed_steps = struct.unpack("<ii", payload)
        return self.sim_observation()

    def sim_fingerprint(self) -> str:
        """What makes two corridors the same task."""
        return f"{self.length}:{self.num_actions}:{self.max_steps}:{self.code.tolist()}"


class CorridorCells(CellRepresentation):
    """The cell of :class:`CodeCorridorEnv`: the position (argmax of the one-hot observation).

    Args:
        in_key: the observation's key.
        length: the corridor's length (its far end), which bounds :meth:`neighbours`;
            ``None``: unbounded.

    Examples:
        >>> CorridorCells().cells(torch.eye(4)[[2, 0]]).tolist()
        [2, 0]
    """

    fields = ("position",)

    def __init__(self, in_key: str = "observation", length: int | None = None) -> None:
        self.in_key, self.length = in_key, length

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        return obs.argmax(-1).to(torch.int64)

    def decode(self, keys: np.ndarray) -> dict[str, np.ndarray]:
        return {"position": np.asarray(keys, dtype=np.int64)}

    def neighbours(self, keys: np.ndarray) -> np.ndarray:
        """The positions one step back and one step on (the goals of policy exploration),
        ``int64 [N, 4]``, negative where there is none (before 0, past ``length``).

        Examples:
            >>> CorridorCells(length=3).neighbours(np.array([0, 3])).tolist()
            [[-1, 1, -1, -1], [2, -1, -1, -1]]
        """
        keys = np.asarray(keys, dtype=np.int64).reshape(-1)
        none = np.full_like(keys, -1)
        on = keys + 1 if self.length is None else np.where(keys < self.length, keys + 1, -1)
        return np.stack([np.where(keys > 0, keys - 1, -1), on, none, none], 1)
