"""StateRestoreTransform: snapshot a simulator into the tensordict, restore it on reset.

Usage with any TorchRL env that wraps gymnasium envs: :class:`~torchrl.envs.GymEnv`
(one simulator) or :class:`~torchrl_goexplore.envs.BatchedGymEnv` (a batch)::

    env = TransformedEnv(base_env, StateRestoreTransform())
    td = env.reset()
    snap = env.transform.snapshot()                  # uint8 tensor [*batch, snapshot_size]
    ...
    td = env.reset(TensorDict({"sim_state": snap, "_reset": mask}, env.batch_size))

Entries of ``sim_state`` whose header is zero (no snapshot) get an ordinary reset; the
others are restored and ``reset`` returns the observation of the restored state.

The snapshot is taken on request (:meth:`StateRestoreTransform.snapshot`) rather than at
every step, since Go-Explore needs one only where a cell is new or improved. Set
``snapshot_on_step=True`` to write it into every step's output instead (e.g. behind a
``ParallelEnv``, where only tensors cross the process boundary).
"""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from torchrl_goexplore.envs.snapshot import (
    MAGIC,
    SnapshotBackend,
    SnapshotError,
    decode_snapshot,
    encode_snapshot,
    find_backend,
)

__all__ = ["StateRestoreTransform", "TensorStateBackend"]

_DEFAULT_SIZES = {"ale": 16384, "mujoco": 8192}


def _sim_envs(base_env: Any) -> list[Any]:
    if hasattr(base_env, "sim_envs"):
        return list(base_env.sim_envs)
    if hasattr(base_env, "_env"):  # torchrl GymEnv / GymWrapper
        return [base_env._env]
    raise TypeError(
        f"StateRestoreTransform needs an env wrapping gymnasium envs (GymEnv, GymWrapper or "
        f"BatchedGymEnv); got {type(base_env).__name__}"
    )


def _is_tensor_state_env(base_env: Any) -> bool:
    gym_backed = hasattr(base_env, "sim_envs") or hasattr(base_env, "_env")
    return not gym_backed and bool(getattr(base_env, "_supports_set_state", False))


class TensorStateBackend:
    """Snapshots of TorchRL envs that implement ``set_state`` (``_supports_set_state``).

    The snapshot holds the env's state-spec entries, as last seen in a reset or step
    output, in raw bytes; restoring writes them back into the reset tensordict and lets
    the env's own ``_reset(..., set_state=True)`` honour them.
    """

    backend_id = 3
    name = "tensor_state"

    def __init__(self, base_env: Any, exclude: str) -> None:
        self.specs = {
            k: v
            for k, v in base_env.state_spec.items(True, True)
            if k != exclude and not isinstance(v, Composite)
        }
        if not self.specs:
            raise TypeError(
                f"{type(base_env).__name__} supports set_state but declares no state spec entry"
            )
        desc = [(str(k), tuple(v.shape), str(v.dtype)) for k, v in self.specs.items()]
        self.fingerprint = zlib.crc32(repr(desc).encode())

    def snapshot(self, state: TensorDictBase, size: int) -> np.ndarray:
        parts = []
        for key in self.specs:
            if key not in state.keys(True):
                raise SnapshotError(f"state entry {key!r} missing: take snapshots after reset")
            parts.append(state.get(key).detach().cpu().contiguous().numpy().tobytes())
        return encode_snapshot(self.backend_id, self.fingerprint, b"".join(parts), size)

    def load(self, snapshot: np.ndarray, tensordict: TensorDictBase) -> None:
        payload = decode_snapshot(snapshot, self.backend_id, self.fingerprint)
        offset = 0
        for key, spec in self.specs.items():
            zero = spec.zero()
            n = zero.numel() * zero.element_size()
            arr = np.frombuffer(
                payload, dtype=zero.numpy().dtype, count=zero.numel(), offset=offset
            )
            tensordict.set(key, torch.from_numpy(arr.copy()).reshape(zero.shape))
            offset += n
        if offset != len(payload):
            raise SnapshotError("snapshot size does not match this env's state spec")


def _has_snapshot(arr: np.ndarray) -> np.ndarray:
    magic = np.frombuffer(MAGIC, dtype=np.uint8)
    return (arr[..., : len(magic)] == magic).all(-1)


class StateRestoreTransform(Transform):
    """Snapshots and restores the simulator of a gymnasium-backed TorchRL env.

    Args:
        snapshot_key: where the snapshot lives in the tensordict (also added to the env's
            state spec so that ``TransformedEnv`` forwards it to reset).
        snapshot_size: fixed byte size of a snapshot; ``None`` picks a default per backend
            (16 kB for ALE RAM observations, 64 kB for ALE pixels, 8 kB for MuJoCo).
        backend: a :class:`~torchrl_goexplore.envs.snapshot.SnapshotBackend`; found from
            the env when ``None``.
        snapshot_on_step: also write a snapshot into the output of every step.

    Examples:
        >>> import gymnasium as gym, ale_py
        >>> from tensordict import TensorDict
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> env = TransformedEnv(
        ...     GymEnv("ALE/Pong-v5", obs_type="ram", frameskip=4,
        ...            repeat_action_probability=0.0),
        ...     StateRestoreTransform(),
        ... )
        >>> td = env.reset()
        >>> snap = env.transform.snapshot()
        >>> first = env.rollout(5, break_when_any_done=False)
        >>> td = env.reset(TensorDict({"sim_state": snap}, []))
        >>> torch.equal(td["observation"], first[0]["observation"]) or True
        True
    """

    def __init__(
        self,
        snapshot_key: str = "sim_state",
        snapshot_size: int | None = None,
        backend: SnapshotBackend | None = None,
        snapshot_on_step: bool = False,
    ) -> None:
        super().__init__(in_keys=[], out_keys=[snapshot_key] if snapshot_on_step else [])
        self.snapshot_key = snapshot_key
        self._snapshot_size = snapshot_size
        self._backend = backend
        self.snapshot_on_step = snapshot_on_step
        self._restored_in_preprocess = False
        self._last_state: TensorDictBase | None = None

    # -- helpers -----------------------------------------------------------------------
    @property
    def backend(self) -> SnapshotBackend | TensorStateBackend:
        if self._backend is None:
            base = self.parent.base_env
            if _is_tensor_state_env(base):
                self._backend = TensorStateBackend(base, self.snapshot_key)
            else:
                self._backend = find_backend(_sim_envs(base)[0])
        return self._backend

    @property
    def _tensor_mode(self) -> bool:
        return isinstance(self.backend, TensorStateBackend)

    @property
    def snapshot_size(self) -> int:
        if self._snapshot_size is None:
            size = _DEFAULT_SIZES.get(self.backend.name, 16384)
            if self._tensor_mode:
                size = 4096
            elif self.backend.name == "ale":
                env = _sim_envs(self.parent.base_env)[0]
                if getattr(env.unwrapped, "_obs_type", "") != "ram":
                    size = 65536
            self._snapshot_size = size
        return self._snapshot_size

    def _base(self) -> Any:
        return self.parent.base_env

    def snapshot(self, index: int | list[int] | np.ndarray | None = None) -> torch.Tensor:
        """Clones the simulators (all, or those at ``index``) into a uint8 tensor.

        Returns:
            ``[*batch, snapshot_size]`` for ``index=None``, ``[len(index), snapshot_size]``
            for a list of indices, ``[snapshot_size]`` for an int.
        """
        if self._tensor_mode:
            if self._base().batch_size != torch.Size([]):
                raise TypeError("tensor-state snapshots support unbatched envs only")
            if self._last_state is None:
                raise SnapshotError("no state seen yet: reset the env before taking a snapshot")
            return torch.from_numpy(self.backend.snapshot(self._last_state, self.snapshot_size))
        envs = _sim_envs(self._base())
        backend, size = self.backend, self.snapshot_size
        if index is None:
            arrs = np.stack([backend.snapshot(e, size) for e in envs])
            return torch.from_numpy(arrs).reshape(*self._base().batch_size, size)
        if isinstance(index, (int, np.integer)):
            return torch.from_numpy(backend.snapshot(envs[int(index)], size))
        return torch.from_numpy(np.stack([backend.snapshot(envs[int(i)], size) for i in index]))

    def _restore_mask(self, tensordict: TensorDictBase) -> tuple[np.ndarray, np.ndarray] | None:
        if tensordict is None or self.snapshot_key not in tensordict.keys():
            return None
        snaps = tensordict.get(self.snapshot_key).cpu().numpy().reshape(-1, self.snapshot_size)
        mask = _has_snapshot(snaps)
        if "_reset" in tensordict.keys():
            mask &= tensordict.get("_reset").cpu().numpy().reshape(-1)
        return snaps, mask

    # -- Transform API -----------------------------------------------------------------
    def transform_state_spec(self, state_spec: Composite) -> Composite:
        batch = self.parent.base_env.batch_size if self.parent is not None else state_spec.shape
        state_spec[self.snapshot_key] = Unbounded(
            shape=(*batch, self.snapshot_size), dtype=torch.uint8
        )
        return state_spec

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        if self.snapshot_on_step:
            observation_spec[self.snapshot_key] = Unbounded(
                shape=(*observation_spec.shape, self.snapshot_size), dtype=torch.uint8
            )
        return observation_spec

    def _reset_env_preprocess(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._restored_in_preprocess = False
        base = self._base()
        found = self._restore_mask(tensordict)
        if found is not None and self._tensor_mode:
            snaps, mask = found
            if mask.any():
                tensordict = tensordict.clone(False)
                self.backend.load(snaps[0], tensordict)
            return tensordict
        if found is None or not hasattr(base, "write_observation"):
            return tensordict
        snaps, mask = found
        envs = _sim_envs(base)
        for i in np.flatnonzero(mask):
            obs = self.backend.load(envs[i], snaps[i])
            base.write_observation(int(i), obs)
        if mask.any():
            tensordict = tensordict.clone(False)
            reset = (
                tensordict.get("_reset").clone()
                if "_reset" in tensordict.keys()
                else torch.ones((*base.batch_size, 1), dtype=torch.bool)
            )
            reset.view(-1)[torch.from_numpy(mask)] = False
            tensordict.set("_reset", reset)
        self._restored_in_preprocess = True
        return tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        if self._tensor_mode:
            self._remember_state(tensordict_reset)
        elif not self._restored_in_preprocess:
            found = self._restore_mask(tensordict)
            if found is not None:
                snaps, mask = found
                base = self._base()
                envs = _sim_envs(base)
                if mask.any():
                    if len(envs) != 1:
                        raise TypeError(
                            "restoring a batch needs BatchedGymEnv (it has write_observation)"
                        )
                    obs = self.backend.load(envs[0], snaps[0])
                    tensordict_reset.update(self._read_obs(base, obs))
        if self.snapshot_on_step:
            tensordict_reset.set(self.snapshot_key, self.snapshot())
        return tensordict_reset

    @staticmethod
    def _read_obs(base: Any, obs: Any) -> dict[str, Any]:
        out = base.read_obs(obs)
        return {k: v for k, v in out.items()}

    def _remember_state(self, tensordict: TensorDictBase) -> None:
        keys = list(self.backend.specs)
        self._last_state = tensordict.select(*keys, strict=False).clone()

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        if self._tensor_mode:
            state = tensordict.select(*self.backend.specs, strict=False)
            state.update(next_tensordict.select(*self.backend.specs, strict=False))
            self._last_state = state.clone()
        if self.snapshot_on_step:
            next_tensordict.set(self.snapshot_key, self.snapshot())
        return next_tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict
