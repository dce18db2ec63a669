"""A batch of gymnasium envs stepped in one process, one tensordict for the whole batch.

Go-Explore steps many short rollouts from restored states. TorchRL's ``SerialEnv`` builds a
tensordict per sub-env and step; with emulators as fast as ALE that overhead is of the same
order as the emulation itself. :class:`BatchedGymEnv` writes every sub-env's output into
preallocated numpy buffers and builds one tensordict of batch size ``[B]`` per step, which
keeps the TorchRL per-step cost amortised over the batch.

Sub-envs that are done stop being stepped (their outputs repeat with zero reward and
``done=True``) until they are reset or restored, which is exactly the "explore until L
steps or the episode's end" semantics of Supplementary Algorithm 1.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

__all__ = ["BatchedGymEnv"]


def _box_spec(space: gym.spaces.Box, batch: int) -> Any:
    dtype = torch.from_numpy(np.zeros(0, dtype=space.dtype)).dtype
    shape = (batch, *space.shape)
    if np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high)):
        low = torch.as_tensor(np.broadcast_to(space.low, shape).copy())
        high = torch.as_tensor(np.broadcast_to(space.high, shape).copy())
        return Bounded(low=low, high=high, shape=shape, dtype=dtype)
    return Unbounded(shape=shape, dtype=dtype)


def _obs_entries(space: gym.Space) -> dict[str, gym.spaces.Box]:
    if isinstance(space, gym.spaces.Dict):
        return dict(space.spaces.items())
    return {"observation": space}


class BatchedGymEnv(EnvBase):
    """``B`` gymnasium envs behind one TorchRL env of batch size ``[B]``.

    Args:
        env_fn: a picklable callable that builds one gymnasium env.
        num_envs: the batch size ``B``.
        observation_key: the key for a ``Box`` observation; dict observation spaces keep
            their own keys.
        seed: seeds sub-env ``i`` with ``seed + i`` on the first reset (or with ``seed[i]``,
            one seed per sub-env).
        device: device of the output tensordicts.

    Examples:
        >>> import gymnasium as gym
        >>> env = BatchedGymEnv(lambda: gym.make("CartPole-v1"), num_envs=3)
        >>> td = env.reset()
        >>> td = env.rand_step(td)
        >>> td["next", "observation"].shape
        torch.Size([3, 4])
    """

    def __init__(
        self,
        env_fn: Callable[[], gym.Env],
        num_envs: int,
        *,
        observation_key: str = "observation",
        seed: int | Sequence[int] | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if isinstance(seed, Sequence) and len(seed) != num_envs:
            raise ValueError(f"seed gives {len(seed)} seeds for {num_envs} envs: give one or all")
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        self.env_fn = env_fn
        self.num_envs = num_envs
        self.envs: list[gym.Env] = [env_fn() for _ in range(num_envs)]
        first = self.envs[0]
        self._obs_space = _obs_entries(first.observation_space)
        if not isinstance(first.observation_space, gym.spaces.Dict):
            self._obs_space = {observation_key: first.observation_space}
        self._dict_obs = isinstance(first.observation_space, gym.spaces.Dict)
        self._obs_buffers = {
            k: np.zeros((num_envs, *s.shape), dtype=s.dtype) for k, s in self._obs_space.items()
        }
        self._done = np.zeros(num_envs, dtype=bool)
        self._reward = np.zeros(num_envs, dtype=np.float32)
        self._terminated = np.zeros(num_envs, dtype=bool)
        self._truncated = np.zeros(num_envs, dtype=bool)
        self._seed = seed
        self._seeded = False
        self._make_specs(first)

    def _make_specs(self, env: gym.Env) -> None:
        b = self.num_envs
        self.observation_spec = Composite(
            {k: _box_spec(s, b) for k, s in self._obs_space.items()}, shape=(b,)
        )
        space = env.action_space
        if isinstance(space, gym.spaces.Discrete):
            self.action_spec = Categorical(int(space.n), shape=(b,), dtype=torch.int64)
            self._discrete = True
        elif isinstance(space, gym.spaces.Box):
            self.action_spec = _box_spec(space, b)
            self._discrete = False
        else:
            raise TypeError(
                f"action space {space} not supported: use Discrete or Box action spaces"
            )
        self.reward_spec = Unbounded(shape=(b, 1), dtype=torch.float32)
        self.done_spec = Composite(
            done=Categorical(2, shape=(b, 1), dtype=torch.bool),
            terminated=Categorical(2, shape=(b, 1), dtype=torch.bool),
            truncated=Categorical(2, shape=(b, 1), dtype=torch.bool),
            shape=(b,),
        )

    # -- the restore backend (used by StateRestoreTransform) ----------------------------
    def restore_backend(self) -> Any:
        """The :class:`~torchrl_goexplore.envs.backends.BatchedGymBackend` of this env."""
        from torchrl_goexplore.envs.backends import BatchedGymBackend

        return BatchedGymBackend(self)

    @property
    def sim_envs(self) -> Sequence[gym.Env]:
        """The gymnasium envs, one per batch entry."""
        return self.envs

    def write_observation(self, index: int, obs: Any) -> None:
        """Sets the cached observation of sub-env ``index`` (after a restore) and clears done."""
        self._store_obs(index, obs)
        self._done[index] = False
        self._terminated[index] = False
        self._truncated[index] = False

    @property
    def done_mask(self) -> np.ndarray:
        """Which sub-envs are done (read-only view)."""
        return self._done

    # -----------------------------------------------------------------------------------
    def _store_obs(self, index: int, obs: Any) -> None:
        if self._dict_obs:
            for k, buf in self._obs_buffers.items():
                buf[index] = obs[k]
        else:
            next(iter(self._obs_buffers.values()))[index] = obs

    def _store_many(self, index: np.ndarray, observations: Sequence[Any]) -> None:
        """:meth:`_store_obs` of several sub-envs, one numpy write per buffer."""
        if self._dict_obs:
            for k, buf in self._obs_buffers.items():
                buf[index] = [obs[k] for obs in observations]
        else:
            next(iter(self._obs_buffers.values()))[index] = observations

    def _output(self, with_reward: bool) -> TensorDictBase:
        b = self.num_envs
        data = {k: torch.from_numpy(v.copy()) for k, v in self._obs_buffers.items()}
        data["done"] = torch.from_numpy(self._done.copy()).view(b, 1)
        data["terminated"] = torch.from_numpy(self._terminated.copy()).view(b, 1)
        data["truncated"] = torch.from_numpy(self._truncated.copy()).view(b, 1)
        if with_reward:
            data["reward"] = torch.from_numpy(self._reward.copy()).view(b, 1)
        return TensorDict(data, batch_size=self.batch_size, device=self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").view(-1).cpu().numpy()
        else:
            mask = np.ones(self.num_envs, dtype=bool)
        for i in np.flatnonzero(mask):
            if not self._seeded and self._seed is not None:
                obs, _ = self.envs[i].reset(seed=self._sub_seed(int(i)))
            else:
                obs, _ = self.envs[i].reset()
            self.write_observation(int(i), obs)
        if mask.all():
            self._seeded = True
        return self._output(with_reward=False)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        self.step_arrays(tensordict.get("action").cpu().numpy())
        return self._output(with_reward=True)

    def step_arrays(self, actions: np.ndarray) -> None:
        """``step`` on numpy: steps the sub-envs that are not done with ``actions[i]``
        (``[B, *action_shape]``) and leaves the outputs in :attr:`buffers`, with no
        tensordict.

        The exploration kernel steps the batch this way
        (:mod:`~torchrl_goexplore.explore.steps`), without the tensordicts and checks of
        ``EnvBase.step``.
        """
        self._reward[:] = 0.0
        live = np.flatnonzero(~self._done)
        if len(live):
            chosen = actions[live]
            # gymnasium's discrete spaces take Python ints
            chosen = chosen.reshape(len(live)).tolist() if self._discrete else list(chosen)
            envs = self.envs
            steps = [envs[i].step(a) for i, a in zip(live.tolist(), chosen)]
            observations, rewards, terminated, truncated, _ = zip(*steps)
            self._store_many(live, observations)
            self._reward[live] = rewards
            self._terminated[live] = terminated
            self._truncated[live] = truncated
            # done is terminated | truncated for every entry (a reset or restore clears
            # all three), so one write of the whole batch sets the live entries' flags
            np.logical_or(self._terminated, self._truncated, out=self._done)

    @property
    def buffers(self) -> dict[str, np.ndarray]:
        """The outputs of the last reset or step, by key: each observation key,
        ``"reward"``, ``"done"``, ``"terminated"`` (``[B]``). The arrays themselves, which
        the next reset or step overwrites: copy what is kept."""
        return {
            **self._obs_buffers,
            "reward": self._reward,
            "done": self._done,
            "terminated": self._terminated,
        }

    def _sub_seed(self, index: int) -> int:
        if isinstance(self._seed, Sequence):
            return int(self._seed[index])
        return int(self._seed) + index

    def _set_seed(self, seed: int | Sequence[int] | None) -> None:
        self._seed = seed
        self._seeded = False
        for i, env in enumerate(self.envs):
            env.action_space.seed(None if seed is None else self._sub_seed(i))

    def close(self, *, raise_if_closed: bool = True) -> None:
        for env in self.envs:
            env.close()
        super().close(raise_if_closed=raise_if_closed)
