"""Restore backends: how :class:`~torchrl_goexplore.envs.StateRestoreTransform` reaches an env.

A :class:`RestoreBackend` connects the entries of one TorchRL env's batch to snapshots: it
takes them, validates a snapshot for an entry, and restores entries around the env's reset.
The transform asks its backend and nothing else, so it works on any env that has one:

* :class:`BatchedGymBackend`: a :class:`~torchrl_goexplore.envs.BatchedGymEnv` (a batch of
  gymnasium envs); restores before the reset, which then skips the restored entries.
* :class:`GymEnvBackend`: a torchrl ``GymEnv`` / ``GymWrapper`` (one gymnasium env);
  restores after the reset and writes the restored observation into its output.
* :class:`TensorStateBackend`: a TorchRL env that implements ``set_state`` (its state is
  the tensors of its state spec); the env's own ``reset(..., set_state=True)`` restores.

The gymnasium backends clone the simulators with a
:class:`~torchrl_goexplore.envs.snapshot.SnapshotBackend` (ALE, MuJoCo, or the generic
``get_sim_state`` protocol). :func:`restore_backend_for` picks the backend of an env; an env
of your own can provide one by defining a ``restore_backend()`` method.
"""

from __future__ import annotations

import abc
import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Composite
from torchrl.envs import EnvBase, GymWrapper
from torchrl.envs.batched_envs import BatchedEnvBase

from torchrl_goexplore.envs.snapshot import (
    SnapshotBackend,
    SnapshotError,
    decode_snapshot,
    encode_snapshot,
)
from torchrl_goexplore.envs.snapshot_backends import find_backend

__all__ = [
    "BatchedGymBackend",
    "GymEnvBackend",
    "RestoreBackend",
    "TensorStateBackend",
    "restore_backend_for",
    "step_actions",
]


class RestoreBackend(abc.ABC):
    """What :class:`~torchrl_goexplore.envs.StateRestoreTransform` needs from an env.

    Entries are addressed by their flat index in the env's batch (``0`` for an unbatched
    env). A restore is two-phase: :meth:`decode` validates every snapshot to restore before
    anything changes, then :meth:`restore_before_reset` and :meth:`restore_after_reset`
    restore the entries, on either side of the env's own reset.

    Attributes:
        batch_size: the env's batch size.
    """

    batch_size: torch.Size

    @abc.abstractmethod
    def default_snapshot_size(self) -> int:
        """A fixed snapshot size (bytes) that holds any snapshot of this env."""

    @abc.abstractmethod
    def snapshot(self, indices: Sequence[int], size: int) -> np.ndarray:
        """Snapshots of the entries ``indices``: ``uint8 [len(indices), size]``."""

    @abc.abstractmethod
    def decode(self, index: int, snapshot: np.ndarray) -> bytes:
        """Validates ``snapshot`` for entry ``index``; returns its payload.

        Raises:
            SnapshotError: not a valid snapshot of this env (the message says why).
        """

    def restore_before_reset(
        self, tensordict: TensorDictBase, payloads: dict[int, bytes]
    ) -> TensorDictBase:
        """Restores ``payloads`` (entry -> payload) before the env's reset.

        Returns the tensordict the env's reset gets. The default restores nothing.
        """
        return tensordict

    def restore_after_reset(
        self, tensordict_reset: TensorDictBase, payloads: dict[int, bytes]
    ) -> TensorDictBase:
        """Restores ``payloads`` after the env's reset; returns the updated reset output.

        The default restores nothing.
        """
        return tensordict_reset

    def replay(
        self, tensordict_reset: TensorDictBase, index: int, actions: np.ndarray
    ) -> TensorDictBase:
        """Steps entry ``index``'s simulator with ``actions`` (resetting where an episode
        ends) and writes the observation it ends in into ``tensordict_reset``.

        Raises:
            TypeError: the default: this backend cannot step its simulators.
        """
        raise TypeError(
            f"{type(self).__name__} cannot step its env's simulators below the transforms: "
            "replays need a torchrl GymEnv / GymWrapper"
        )

    @property
    def observes_steps(self) -> bool:
        """Whether :meth:`observe` must see every reset and step."""
        return False

    @property
    def restores_after_reset(self) -> bool:
        """Whether :meth:`restore_after_reset` writes the restored observation into the
        reset output (then no transform may come between the env and the restore)."""
        return False

    def observe(
        self, tensordict: TensorDictBase, next_tensordict: TensorDictBase | None = None
    ) -> None:
        """Sees a reset output, or a step's input and output (for backends whose state
        lives in the tensordicts). The default does nothing."""
        return None


class _GymSimBackend(RestoreBackend):
    """Shared by the backends whose entries are gymnasium envs."""

    def __init__(self, sims: Sequence[Any], sim_backend: SnapshotBackend | None) -> None:
        self.sims = list(sims)
        self.sim_backend = sim_backend if sim_backend is not None else find_backend(sims[0])

    def default_snapshot_size(self) -> int:
        return self.sim_backend.default_size(self.sims[0])

    def snapshot(self, indices: Sequence[int], size: int) -> np.ndarray:
        backend, sims = self.sim_backend, self.sims
        out = np.empty((len(indices), size), dtype=np.uint8)
        for row, i in enumerate(indices):
            out[row] = backend.snapshot(sims[int(i)], size)
        return out

    def decode(self, index: int, snapshot: np.ndarray) -> bytes:
        return self.sim_backend.decode(self.sims[index], snapshot)


class BatchedGymBackend(_GymSimBackend):
    """The restore backend of a :class:`~torchrl_goexplore.envs.BatchedGymEnv`.

    Restores each entry's gymnasium env, writes its observation with
    ``write_observation`` and takes the entry out of the reset, all before the reset, so a
    partly restored batch costs one reset call.

    Args:
        env: the batched env.
        sim_backend: how to clone its gymnasium envs; found from the first when ``None``.

    Examples:
        >>> from torchrl_goexplore.envs import AtariExploreEnvFactory, BatchedGymEnv
        >>> env = BatchedGymEnv(AtariExploreEnvFactory("ALE/Pong-v5"), num_envs=2)
        >>> backend = env.restore_backend()
        >>> _ = env.reset()
        >>> backend.snapshot([0, 1], backend.default_snapshot_size()).shape
        (2, 16384)
    """

    def __init__(self, env: Any, sim_backend: SnapshotBackend | None = None) -> None:
        super().__init__(env.sim_envs, sim_backend)
        self.env = env
        self.batch_size = env.batch_size

    def restore_before_reset(
        self, tensordict: TensorDictBase, payloads: dict[int, bytes]
    ) -> TensorDictBase:
        if not payloads:
            return tensordict
        for i, payload in payloads.items():
            self.env.write_observation(i, self.sim_backend.restore(self.sims[i], payload))
        tensordict = tensordict.clone(False)
        reset = tensordict.get("_reset", None)
        reset = (
            reset.clone()
            if reset is not None
            else torch.ones((*self.batch_size, 1), dtype=torch.bool)
        )
        reset.view(-1)[list(payloads)] = False
        tensordict.set("_reset", reset)
        return tensordict


class GymEnvBackend(_GymSimBackend):
    """The restore backend of a torchrl ``GymEnv`` / ``GymWrapper`` (one gymnasium env).

    Restores after the env's reset and writes the restored observation into the reset
    output (``read_obs``). torchrl keeps the gymnasium env in the wrapper's ``_env``, its
    only handle on it.

    Args:
        env: the torchrl wrapper.
        sim_backend: how to clone the gymnasium env; found from it when ``None``.

    Examples:
        >>> from torchrl.envs import GymEnv
        >>> env = GymEnv("Hopper-v5")
        >>> backend = GymEnvBackend(env)
        >>> _ = env.reset()
        >>> backend.snapshot([0], 8192).shape
        (1, 8192)
    """

    def __init__(self, env: GymWrapper, sim_backend: SnapshotBackend | None = None) -> None:
        if tuple(env.batch_size) != ():
            raise TypeError(
                f"GymEnvBackend needs an unbatched GymEnv, got batch size {tuple(env.batch_size)}"
                ": wrap each env in StateRestoreTransform instead"
            )
        super().__init__([env._env], sim_backend)
        self.env = env
        self.batch_size = env.batch_size

    def restore_after_reset(
        self, tensordict_reset: TensorDictBase, payloads: dict[int, bytes]
    ) -> TensorDictBase:
        if payloads:
            obs = self.sim_backend.restore(self.sims[0], payloads[0])
            tensordict_reset.update(dict(self.env.read_obs(obs).items()))
        return tensordict_reset

    @property
    def restores_after_reset(self) -> bool:
        return True

    def replay(
        self, tensordict_reset: TensorDictBase, index: int, actions: np.ndarray
    ) -> TensorDictBase:
        obs = step_actions(self.sims[index], actions)
        return tensordict_reset.update(dict(self.env.read_obs(obs).items()))


class TensorStateBackend(RestoreBackend):
    """The restore backend of a TorchRL env that implements ``set_state``.

    The snapshot holds the env's state-spec entries, as last seen in a reset or step
    output, in raw bytes. Restoring writes them into the reset input, which the env's own
    ``reset(..., set_state=True)`` honours; a reset that does not (``set_state`` not given)
    raises rather than leave the env elsewhere. Unbatched envs only.

    Args:
        env: the TorchRL env.
        exclude: a state-spec key that is not part of the state (the snapshot key).

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl.envs.custom.pendulum import PendulumEnv
        >>> from torchrl_goexplore.envs import StateRestoreTransform
        >>> env = TransformedEnv(PendulumEnv(), StateRestoreTransform())
        >>> data = env.rollout(3)
        >>> env.transform.restore_at_reset(env.transform.snapshot())
        >>> td = env.reset(set_state=True)
        >>> torch.equal(td["th"], data[-1]["next", "th"])
        True
        >>> isinstance(env.transform.backend, TensorStateBackend)
        True
    """

    name = "tensor_state"
    backend_id = 3

    def __init__(self, env: EnvBase, exclude: str = "sim_state") -> None:
        if tuple(env.batch_size) != ():
            raise TypeError(
                f"tensor-state snapshots support unbatched envs only, got batch size "
                f"{tuple(env.batch_size)}"
            )
        self.batch_size = env.batch_size
        self.specs = {
            k: v
            for k, v in env.state_spec.items(True, True)
            if k != exclude and not isinstance(v, Composite)
        }
        if not self.specs:
            raise TypeError(
                f"{type(env).__name__} supports set_state but declares no state spec entry"
            )
        desc = [(str(k), tuple(v.shape), str(v.dtype)) for k, v in self.specs.items()]
        self.fingerprint = zlib.crc32(repr(desc).encode())
        self._last: TensorDictBase | None = None

    def default_snapshot_size(self) -> int:
        size = sum(v.zero().numel() * v.zero().element_size() for v in self.specs.values())
        return max(4096, -(-(size + 64) // 1024) * 1024)

    @property
    def observes_steps(self) -> bool:
        return True

    def observe(
        self, tensordict: TensorDictBase, next_tensordict: TensorDictBase | None = None
    ) -> None:
        state = tensordict.select(*self.specs, strict=False)
        if next_tensordict is not None:
            state.update(next_tensordict.select(*self.specs, strict=False))
        self._last = state.clone()

    def snapshot(self, indices: Sequence[int], size: int) -> np.ndarray:
        if self._last is None:
            raise SnapshotError("no state seen yet: reset the env before taking a snapshot")
        parts = []
        for key in self.specs:
            if key not in self._last.keys(True):
                raise SnapshotError(f"state entry {key!r} missing: take snapshots after reset")
            parts.append(self._last.get(key).detach().cpu().contiguous().numpy().tobytes())
        snap = encode_snapshot(self.backend_id, self.fingerprint, b"".join(parts), size)
        return np.stack([snap for _ in indices])

    def decode(self, index: int, snapshot: np.ndarray) -> bytes:
        payload = decode_snapshot(snapshot, self.backend_id, self.fingerprint)
        need = sum(v.zero().numel() * v.zero().element_size() for v in self.specs.values())
        if len(payload) != need:
            raise SnapshotError(
                f"snapshot holds {len(payload)} bytes of state, this env's state spec {need}"
            )
        return payload

    def _state_of(self, payload: bytes) -> dict[Any, torch.Tensor]:
        out, offset = {}, 0
        for key, spec in self.specs.items():
            zero = spec.zero()
            arr = np.frombuffer(
                payload, dtype=zero.numpy().dtype, count=zero.numel(), offset=offset
            )
            out[key] = torch.from_numpy(arr.copy()).reshape(zero.shape)
            offset += zero.numel() * zero.element_size()
        return out

    def restore_before_reset(
        self, tensordict: TensorDictBase, payloads: dict[int, bytes]
    ) -> TensorDictBase:
        if not payloads:
            return tensordict
        tensordict = tensordict.clone(False)
        for key, value in self._state_of(payloads[0]).items():
            tensordict.set(key, value)
        return tensordict

    def restore_after_reset(
        self, tensordict_reset: TensorDictBase, payloads: dict[int, bytes]
    ) -> TensorDictBase:
        if payloads:
            for key, value in self._state_of(payloads[0]).items():
                got = tensordict_reset.get(key, None)
                if got is not None and not torch.equal(got, value):
                    raise SnapshotError(
                        f"env 0: the reset did not restore state entry {key!r}: call "
                        "reset(tensordict, set_state=True)"
                    )
        return tensordict_reset


def restore_backend_for(env: EnvBase, snapshot_key: str = "sim_state") -> RestoreBackend:
    """The restore backend of a TorchRL env.

    In order: the env's own ``restore_backend()``, :class:`GymEnvBackend` for a torchrl
    ``GymEnv`` / ``GymWrapper``, :class:`TensorStateBackend` for an env that supports
    ``set_state``.

    Raises:
        TypeError: the env has none (the message says what would have one). Batched torchrl
            envs (``SerialEnv``, ``ParallelEnv``) have none: put the transform in each
            sub-env instead.

    Examples:
        >>> from torchrl.envs import GymEnv
        >>> type(restore_backend_for(GymEnv("Hopper-v5"))).__name__
        'GymEnvBackend'
    """
    own = getattr(type(env), "restore_backend", None)
    if callable(own):
        return env.restore_backend()
    if isinstance(env, GymWrapper):
        return GymEnvBackend(env)
    if isinstance(env, BatchedEnvBase):
        raise TypeError(
            f"StateRestoreTransform cannot restore the sub-envs of a {type(env).__name__}: "
            "put it in each sub-env instead, e.g. SerialEnv(n, lambda: TransformedEnv("
            "GymEnv(...), StateRestoreTransform(snapshot_on_step=True)))"
        )
    if env._supports_set_state:  # torchrl's flag for envs whose reset honours set_state
        return TensorStateBackend(env, snapshot_key)
    raise TypeError(
        f"StateRestoreTransform needs an env with a restore backend: a BatchedGymEnv, a "
        f"torchrl GymEnv / GymWrapper, a TorchRL env with set_state, or an env defining "
        f"restore_backend(); got {type(env).__name__}"
    )


def step_actions(sim: Any, actions: np.ndarray) -> Any:
    """Steps the gymnasium env ``sim`` with ``actions`` (``[T, *action_shape]``; indices for
    discrete actions), resetting it where an episode ends; returns the last observation
    (``None`` for no actions).

    Examples:
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv
        >>> env = CodeCorridorEnv(length=4, num_actions=2, max_steps=10, code_seed=0)
        >>> _ = env.reset(seed=0)
        >>> step_actions(env, env.code[:2].astype(np.int64)).argmax()  # two cells along
        np.int64(2)
    """
    obs = None
    discrete = actions.ndim == 1 and not np.issubdtype(actions.dtype, np.floating)
    for action in actions:
        obs, _, terminated, truncated, _ = sim.step(int(action) if discrete else action)
        if terminated or truncated:
            obs, _ = sim.reset()
    return obs
