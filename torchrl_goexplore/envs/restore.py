"""StateRestoreTransform: snapshot a simulator into the tensordict, restore it on reset.

Usage with any TorchRL env that has a restore backend
(:mod:`~torchrl_goexplore.envs.backends`): a :class:`~torchrl_goexplore.envs.BatchedGymEnv`
(a batch of gymnasium envs), a torchrl ``GymEnv`` (one) or an env with ``set_state``::

    env = TransformedEnv(base_env, StateRestoreTransform())
    td = env.reset()
    snap = env.transform.snapshot()                  # uint8 tensor [*batch, snapshot_size]
    ...
    td = env.reset(TensorDict({"sim_state": snap, "_reset": mask}, env.batch_size))

Entries of ``sim_state`` that are all zeros (no snapshot) get an ordinary reset; the others
must be valid snapshots of this env (else :class:`~torchrl_goexplore.envs.SnapshotError`
names the entry and the reason, and nothing is restored). ``reset`` returns the observation
of the restored state.

The snapshot is taken on request (:meth:`StateRestoreTransform.snapshot`) rather than at
every step, since Go-Explore needs one only where a cell is new or improved. Set
``snapshot_on_step=True`` to write it into every step's output instead (e.g. behind a
``ParallelEnv``, where only tensors cross the process boundary).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from torchrl_goexplore.envs.backends import RestoreBackend, restore_backend_for
from torchrl_goexplore.envs.snapshot import SnapshotError

__all__ = ["StateRestoreTransform"]


class StateRestoreTransform(Transform):
    """Snapshots and restores the simulators of a TorchRL env.

    What it writes, and so declares, in the state spec (an input of ``reset``) and in the
    observation spec (an output of ``reset`` and ``step``), like TorchRL's
    ``TensorDictPrimer``: ``sim_state``, ``uint8 [*batch, snapshot_size]``.

    * As an input of ``reset``: the snapshots to restore (all-zero entries: an ordinary
      reset).
    * By default, the reset output holds the snapshot each entry was restored from (zeros
      for an ordinary reset), and a step passes the ``sim_state`` of its input on to its
      output unchanged, so a rollout carries the snapshot its episode started from. A step
      whose input has no ``sim_state`` writes none, which keeps the exploration loop free
      of per-step work.
    * With ``snapshot_on_step=True``, every reset and step output holds the snapshot of
      the state it reached.

    Args:
        snapshot_key: where the snapshot lives in the tensordict.
        snapshot_size: fixed byte size of a snapshot; ``None`` asks the backend (16 kB for
            ALE RAM observations, 64 kB for ALE pixels, a bound of the model's snapshots
            for MuJoCo, at least 8 kB).
        backend: a :class:`~torchrl_goexplore.envs.backends.RestoreBackend` of the base env;
            :func:`~torchrl_goexplore.envs.backends.restore_backend_for` picks one when
            ``None``.
        snapshot_on_step: also write a snapshot into the output of every step.

    Raises:
        SnapshotError: on reset, an entry of ``sim_state`` to restore that is neither all
            zeros nor a valid snapshot of this env (marker, version, backend, fingerprint,
            length, checksum), or a ``sim_state`` of the wrong dtype or shape.

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> from torchrl.envs.utils import check_env_specs
        >>> env = TransformedEnv(
        ...     GymEnv("ALE/Pong-v5", obs_type="ram", frame_skip=4,
        ...            repeat_action_probability=0.0),
        ...     StateRestoreTransform(),
        ... )
        >>> check_env_specs(env)
        >>> rollout = env.rollout(5)
        >>> snap = env.transform.snapshot()              # the state after the 5th step
        >>> _ = env.rollout(5)
        >>> td = env.reset(TensorDict({"sim_state": snap}, []))
        >>> torch.equal(td["observation"], rollout[-1]["next", "observation"])
        True
        >>> try:
        ...     env.reset(TensorDict({"sim_state": torch.ones_like(snap)}, []))
        ... except SnapshotError as err:
        ...     print(err)
        env 0: not a snapshot (bad magic bytes): was it written by this library?
    """

    def __init__(
        self,
        snapshot_key: str = "sim_state",
        snapshot_size: int | None = None,
        backend: RestoreBackend | None = None,
        snapshot_on_step: bool = False,
    ) -> None:
        super().__init__(in_keys=[], out_keys=[snapshot_key])
        if snapshot_size is not None and snapshot_size < 1:
            raise ValueError(f"snapshot_size must be >= 1 or None, got {snapshot_size}")
        self.snapshot_key = snapshot_key
        self._snapshot_size = snapshot_size
        self._backend = backend
        self.snapshot_on_step = snapshot_on_step
        self._pending: tuple[torch.Tensor, dict[int, bytes]] | None = None
        self._observes: bool | None = None

    @property
    def backend(self) -> RestoreBackend:
        """The restore backend of the base env (found on first use)."""
        if self._backend is None:
            if self.parent is None:
                raise RuntimeError("StateRestoreTransform is not attached to an env yet")
            self._backend = restore_backend_for(self.parent.base_env, self.snapshot_key)
        return self._backend

    @property
    def snapshot_size(self) -> int:
        """The fixed byte size of this env's snapshots."""
        if self._snapshot_size is None:
            self._snapshot_size = self.backend.default_snapshot_size()
        return self._snapshot_size

    def snapshot(self, index: int | list[int] | np.ndarray | None = None) -> torch.Tensor:
        """Clones the simulators (all, or those at ``index``) into a uint8 tensor.

        Returns:
            ``[*batch, snapshot_size]`` for ``index=None``, ``[len(index), snapshot_size]``
            for a list of indices, ``[snapshot_size]`` for an int.
        """
        backend, size = self.backend, self.snapshot_size
        if index is None:
            n = int(np.prod(backend.batch_size, dtype=np.int64))
            out = backend.snapshot(range(n), size)
            return torch.from_numpy(out).reshape(*backend.batch_size, size)
        if isinstance(index, (int, np.integer)):
            return torch.from_numpy(backend.snapshot([int(index)], size)[0])
        return torch.from_numpy(backend.snapshot([int(i) for i in index], size))

    # -- reading the reset input ---------------------------------------------------------
    def _to_restore(self, tensordict: TensorDictBase | None) -> tuple[torch.Tensor, dict] | None:
        """The validated payloads of the entries to restore, with the restore mask."""
        if tensordict is None or self.snapshot_key not in tensordict.keys():
            return None
        snaps = tensordict.get(self.snapshot_key)
        key, size = self.snapshot_key, self.snapshot_size
        batch = tuple(self.backend.batch_size)
        if snaps.dtype != torch.uint8:
            raise SnapshotError(
                f"{key!r} has dtype {snaps.dtype}; snapshots are torch.uint8 tensors "
                f"[*batch, snapshot_size] (all entries)"
            )
        if tuple(snaps.shape) != (*batch, size):
            raise SnapshotError(
                f"{key!r} has shape {tuple(snaps.shape)}, this env reads {(*batch, size)} "
                f"(batch {batch}, snapshot_size {size}; pad shorter snapshots with zeros)"
            )
        arr = snaps.detach().cpu().numpy().reshape(-1, size)
        mask = arr.any(axis=1)
        reset = tensordict.get("_reset", None)
        if reset is not None:
            mask &= reset.detach().cpu().numpy().reshape(-1).astype(bool)
        payloads = {}
        for i in np.flatnonzero(mask):
            try:
                payloads[int(i)] = self.backend.decode(int(i), arr[i])
            except SnapshotError as err:
                where = i if len(batch) <= 1 else tuple(int(j) for j in np.unravel_index(i, batch))
                raise SnapshotError(f"env {where}: {err}") from None
        if not mask.all():
            snaps = snaps.clone()
            snaps.view(-1, size)[torch.from_numpy(~mask).to(snaps.device)] = 0
        return snaps, payloads

    # -- Transform API -----------------------------------------------------------------
    def transform_state_spec(self, state_spec: Composite) -> Composite:
        batch = self.parent.base_env.batch_size if self.parent is not None else state_spec.shape
        state_spec[self.snapshot_key] = Unbounded(
            shape=(*batch, self.snapshot_size), dtype=torch.uint8
        )
        return state_spec

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec[self.snapshot_key] = Unbounded(
            shape=(*observation_spec.shape, self.snapshot_size), dtype=torch.uint8
        )
        return observation_spec

    def _reset_env_preprocess(self, tensordict: TensorDictBase | None) -> TensorDictBase | None:
        self._pending = self._to_restore(tensordict)
        if self._pending is None:
            return tensordict
        return self.backend.restore_before_reset(tensordict, self._pending[1])

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        pending, self._pending = self._pending, None
        backend = self.backend
        if pending is not None:
            tensordict_reset = backend.restore_after_reset(tensordict_reset, pending[1])
        if backend.observes_steps:
            backend.observe(tensordict_reset)
        if self.snapshot_on_step:
            snap = self.snapshot()
        elif pending is not None:
            snap = pending[0]
        else:
            snap = torch.zeros((*backend.batch_size, self.snapshot_size), dtype=torch.uint8)
        device = tensordict_reset.device
        tensordict_reset.set(self.snapshot_key, snap if device is None else snap.to(device))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        if self._observes is None:
            self._observes = self.backend.observes_steps
        if self._observes:
            self.backend.observe(tensordict, next_tensordict)
        if self.snapshot_on_step:
            snap = self.snapshot()
            device = next_tensordict.device
            next_tensordict.set(self.snapshot_key, snap if device is None else snap.to(device))
        else:
            carried = tensordict.get(self.snapshot_key, None)
            if carried is not None:
                next_tensordict.set(self.snapshot_key, carried)
        return next_tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict
