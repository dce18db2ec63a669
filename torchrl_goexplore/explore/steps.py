"""How an exploration kernel takes one step of its batch: the policy, the env, the cells.

:class:`ExplorationKernel <torchrl_goexplore.explore.kernel.ExplorationKernel>` reads each
step as numpy arrays (the actions, rewards, done flags and cells of every entry) from one
of two steppers:

* :class:`TensorDictSteps`, for any env and policy: the policy writes the action into the
  tensordict, TorchRL's ``step`` of the env returns the next one;
* :class:`ArraySteps`, the fast path of a :class:`~torchrl_goexplore.envs.BatchedGymEnv`
  explored with the built-in repeated-random policy: the same draws of the policy's
  generator and the same sub-env steps, without tensordicts. On Montezuma's Revenge only
  about a third of the 100 entries of a batch are still alive on average, and TorchRL's
  step of the whole batch around the sub-envs' own steps (its output tensordict, spec
  checks and copies) took about 0.4 ms a batched step, 12 microseconds an emulator step
  (the emulator: 430-560), measured in place.

Both give the same arrays for the same env, policy and seeds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase

from torchrl_goexplore.cells.base import CellRepresentation
from torchrl_goexplore.envs.batched import BatchedGymEnv
from torchrl_goexplore.explore.policies import (
    RepeatedRandomContinuousPolicy,
    RepeatedRandomDiscretePolicy,
)

__all__ = ["ArraySteps", "TensorDictSteps", "array_steps_env"]

_Step = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def array_steps_env(explored: Any, policy: Any, cell_repr: CellRepresentation) -> Any:
    """The :class:`~torchrl_goexplore.envs.BatchedGymEnv` that :class:`ArraySteps` can step
    for this kernel, or ``None`` (then :class:`TensorDictSteps`).

    That is the fast path of :func:`~torchrl_goexplore.explore.env.make_exploration_env`
    (the batched env under an idle restore transform), explored with a built-in
    repeated-random policy, by cells that read one observation entry with the default
    :meth:`CellRepresentation.__call__ <torchrl_goexplore.cells.CellRepresentation.__call__>`.

    Args:
        explored: the kernel's :class:`~torchrl_goexplore.explore.env.ExplorationEnv`.
        policy: the kernel's exploration policy.
        cell_repr: the kernel's cells.

    Returns:
        The batched env, or ``None``.
    """
    env = explored.stepped
    if not isinstance(env, BatchedGymEnv) or explored.restore is None:
        return None
    if type(policy) not in (RepeatedRandomDiscretePolicy, RepeatedRandomContinuousPolicy):
        return None
    if getattr(policy, "one_hot_dtype", None) is not None:  # the env takes indices
        return None
    if type(cell_repr).__call__ is not CellRepresentation.__call__:
        return None
    return env if cell_repr.in_key in env.buffers else None


class TensorDictSteps:
    """Steps a kernel's env with TorchRL's ``step``, from the tensordict of a reset.

    Args:
        kernel: the :class:`~torchrl_goexplore.explore.kernel.ExplorationKernel`.
        td: the reset's output (``[entries]``), the snapshot entry left out where the
            kernel takes snapshots itself.
    """

    def __init__(self, kernel: Any, td: TensorDictBase) -> None:
        self.kernel = kernel
        self.td = td
        self.next_td: TensorDictBase | None = None
        self._act: np.ndarray | None = None

    def step(self) -> _Step:
        """One step: ``(action, reward, done, terminated, cells)``, each ``[entries]``
        first (the cells before the end-of-episode cell replaces those of done entries)."""
        k = self.kernel
        if self.next_td is not None:
            # the step's output becomes the next input, with the action just taken
            prev = (
                self.td.get("prev_action") if k._policy_writes_prev else torch.from_numpy(self._act)
            )
            self.td = self.next_td.exclude("reward", "done", "terminated", "truncated")
            self.td.set("prev_action", prev)
        td, b = self.td, k.entries
        k.policy(td)
        out = k._batched(k.explored.step(k._unbatched(td)))
        nxt = self.next_td = out.get("next")
        act = self._act = td.get("action").numpy()
        r = nxt.get("reward").view(b).numpy()
        done = nxt.get("done").view(b).numpy()
        terminated = nxt.get("terminated").view(b).numpy()
        return act, r, done, terminated, k.cell_repr(out).numpy()

    def observation(self, key: Any) -> np.ndarray:
        """Observation ``key`` of the last step's output."""
        return self.next_td.get(key).numpy()

    def policy_output(self, key: Any) -> np.ndarray:
        """What the policy wrote under ``key`` at the last step."""
        return self.td.get(key).detach().cpu().numpy()


class ArraySteps:
    """Steps a :class:`~torchrl_goexplore.envs.BatchedGymEnv` on numpy arrays.

    The built-in policy draws with :meth:`~torchrl_goexplore.explore.policies.
    RepeatedRandomDiscretePolicy.draw_array` (its ``forward`` on numpy), the env
    steps with :meth:`~torchrl_goexplore.envs.BatchedGymEnv.step_arrays`, the cells read
    the observation buffer: the draws, sub-env steps and cells of :class:`TensorDictSteps`.

    Args:
        env: the batched env, just reset (its buffers hold the reset's observations).
        policy: a built-in repeated-random policy.
        cell_repr: cells with the default ``__call__``.
    """

    next_td = None

    def __init__(self, env: BatchedGymEnv, policy: Any, cell_repr: CellRepresentation) -> None:
        self.env, self.policy, self.cell_repr = env, policy, cell_repr
        self.buffers = env.buffers
        self._obs = self.buffers[cell_repr.in_key]
        self._prev: np.ndarray | None = None

    def step(self) -> _Step:
        """:meth:`TensorDictSteps.step`; the reward and done arrays are the env's buffers,
        valid until the next step."""
        act = self._prev = self.policy.draw_array(self.env.num_envs, self._prev)
        self.env.step_arrays(act)
        buf = self.buffers
        cells = self.cell_repr.cells(torch.from_numpy(self._obs)).numpy()
        return act, buf["reward"], buf["done"], buf["terminated"], cells

    def observation(self, key: Any) -> np.ndarray:
        """Observation ``key`` of the last step (the env's buffer)."""
        return self.buffers[key]

    def policy_output(self, key: Any) -> np.ndarray:
        """Raises: the built-in policies write only the action (the kernel asks for
        nothing else)."""
        raise KeyError(f"the built-in policy writes only the action, not {key!r}")
