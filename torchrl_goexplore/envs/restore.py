"""StateRestoreTransform: snapshot a simulator into the tensordict, restore it on reset.

Usage with any TorchRL env that has a restore backend
(:mod:`~torchrl_goexplore.envs.backends`): a :class:`~torchrl_goexplore.envs.BatchedGymEnv`
(a batch of gymnasium envs), a torchrl ``GymEnv`` (one) or an env with ``set_state``::

    env = TransformedEnv(base_env, StateRestoreTransform())
    td = env.reset()
    snap = env.transform.snapshot()                  # uint8 tensor [*batch, snapshot_size]
    ...
    env.transform.restore_at_reset(snap)
    td = env.reset()                                 # the restored state's observation

Entries that are all zeros (no snapshot) get an ordinary reset; the others must be valid
snapshots of this env (else :class:`~torchrl_goexplore.envs.SnapshotError` names the entry
and the reason, and nothing is restored).

The snapshot is taken on request (:meth:`StateRestoreTransform.snapshot`) rather than at
every step, since Go-Explore needs one only where a cell is new or improved, and a plain
rollout carries none (a snapshot is 16 kB a step on Atari). With ``snapshot_on_step=True``
every reset and step output holds the snapshot of its state, TorchRL's model of an env's
state (like ``PendulumEnv``'s ``th``): it is declared in the specs and restored from the
reset's input, ``env.reset(TensorDict({"sim_state": snap}, batch))``. A ``SerialEnv`` /
``ParallelEnv`` of restoring envs needs that, since only declared entries reach its
sub-envs.

:meth:`StateRestoreTransform.replay` steps a restored simulator with raw actions below every
transform: RESTOREDEMO's replay from a demonstration's stored snapshot to the state wanted,
and the no-ops after a reset.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import EnvBase, Transform, TransformedEnv

from torchrl_goexplore.envs.backends import RestoreBackend, restore_backend_for
from torchrl_goexplore.envs.snapshot import SnapshotError

__all__ = ["StateRestoreTransform", "find_restore_transform", "reset_to"]


class StateRestoreTransform(Transform):
    """Snapshots and restores the simulators of a TorchRL env.

    Snapshots are ``uint8 [*batch, snapshot_size]`` tensors (all-zero entries: no snapshot,
    an ordinary reset).

    * By default the transform writes nothing and declares nothing: :meth:`snapshot`
      clones the simulators on request, :meth:`restore_at_reset` restores at the next
      reset, and rollouts, specs and batches are those of the env without the transform.
      A transform later in the stack may also hand the reset a ``sim_state`` entry in its
      ``_reset_env_preprocess`` (as :class:`~torchrl_goexplore.robustify.
      BackwardStartTransform` does).
    * With ``snapshot_on_step=True``, every reset and step output holds ``sim_state``, the
      snapshot of the state it reached, and a ``sim_state`` in the reset's input is
      restored; the specs declare it, like TorchRL's ``TensorDictPrimer``: in the state
      spec (an input of ``reset``; TorchRL passes only declared entries on to a reset) and
      in the observation spec (an output of ``reset`` and ``step``).

    Args:
        snapshot_key: where the snapshot lives in the tensordict.
        snapshot_size: fixed byte size of a snapshot; ``None`` asks the backend (16 kB for
            ALE RAM observations, 64 kB for ALE pixels, a bound of the model's snapshots
            for MuJoCo, at least 8 kB).
        backend: a :class:`~torchrl_goexplore.envs.backends.RestoreBackend` of the base env;
            :func:`~torchrl_goexplore.envs.backends.restore_backend_for` picks one when
            ``None``.
        snapshot_on_step: write a snapshot into the output of every reset and step (and
            declare it in the specs).

    Put it first in a ``TransformedEnv``'s stack, next to the base env, so that every other
    transform processes restored observations as it processes those of an ordinary reset
    (the exploration collector inserts it there). A ``GymEnv`` restores after the env's
    reset, so there a restore through a transform placed above others is refused.

    Raises:
        TypeError: on a restore of a ``GymEnv``, the transform placed after others.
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
        >>> "sim_state" in rollout.keys()                # plain rollouts carry no snapshot
        False
        >>> snap = env.transform.snapshot()              # the state after the 5th step
        >>> _ = env.rollout(5)
        >>> env.transform.restore_at_reset(snap)
        >>> td = env.reset()
        >>> torch.equal(td["observation"], rollout[-1]["next", "observation"])
        True
        >>> try:
        ...     env.transform.restore_at_reset(torch.ones_like(snap))
        ...     env.reset()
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
        super().__init__(in_keys=[], out_keys=[snapshot_key] if snapshot_on_step else [])
        if snapshot_size is not None and snapshot_size < 1:
            raise ValueError(f"snapshot_size must be >= 1 or None, got {snapshot_size}")
        self.snapshot_key = snapshot_key
        self._snapshot_size = snapshot_size
        self._backend = backend
        self.snapshot_on_step = snapshot_on_step
        self._pending: dict[int, bytes] | None = None
        self._requested: torch.Tensor | None = None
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

    def restore_at_reset(self, snapshots: torch.Tensor) -> None:
        """Restores ``snapshots`` (``uint8 [*batch, snapshot_size]``) at the env's next reset.

        All-zero entries get an ordinary reset, and so do the entries that the reset's
        ``_reset`` mask leaves alone. The snapshots are checked at that reset (a
        :class:`~torchrl_goexplore.envs.SnapshotError` then names the entry and the
        reason, and nothing is restored).
        """
        if not isinstance(snapshots, torch.Tensor):
            raise TypeError(
                f"snapshots must be a torch.uint8 tensor, got {type(snapshots).__name__}"
            )
        self._requested = snapshots

    def replay(
        self, tensordict_reset: TensorDictBase, actions: np.ndarray, index: int = 0
    ) -> TensorDictBase:
        """Steps entry ``index``'s simulator with ``actions`` below every transform.

        Call it from a later transform's ``_reset``: the steps are the simulator's own
        (no TorchRL step, no transform sees them, no reward is counted), for RESTOREDEMO's
        replay from a stored snapshot to the state wanted and for no-ops after a reset.
        Where an episode ends during the replay the simulator is reset and the replay goes
        on. The observation it ends in is written into ``tensordict_reset``.

        Args:
            tensordict_reset: the reset output to update.
            actions: ``[T, *action_shape]`` in the simulator's own encoding (indices for
                discrete actions).
            index: the entry (flat index in the env's batch).

        Returns:
            ``tensordict_reset``, updated.

        Raises:
            TypeError: the env's backend cannot step its simulators (only gymnasium
                backends can).
        """
        if len(actions) == 0:
            return tensordict_reset
        return self.backend.replay(tensordict_reset, index, actions)

    # -- reading the reset input ---------------------------------------------------------
    def _snapshots_to_restore(self, tensordict: TensorDictBase | None) -> torch.Tensor | None:
        """The snapshots asked for: by :meth:`restore_at_reset` or in the reset's input."""
        requested, self._requested = self._requested, None
        given = None
        if tensordict is not None and self.snapshot_key in tensordict.keys():
            given = tensordict.get(self.snapshot_key)
        if requested is not None and given is not None:
            raise ValueError(
                f"the reset got snapshots twice: restore_at_reset() and a {self.snapshot_key!r}"
                " entry in its input; give them one way"
            )
        return requested if requested is not None else given

    def _to_restore(self, tensordict: TensorDictBase | None) -> dict[int, bytes] | None:
        """The validated payloads of the entries to restore (entry -> payload)."""
        snaps = self._snapshots_to_restore(tensordict)
        if snaps is None:
            return None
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
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        if reset is not None:
            mask &= reset.detach().cpu().numpy().reshape(-1).astype(bool)
        payloads = {}
        for i in np.flatnonzero(mask):
            try:
                payloads[int(i)] = self.backend.decode(int(i), arr[i])
            except SnapshotError as err:
                where = i if len(batch) <= 1 else tuple(int(j) for j in np.unravel_index(i, batch))
                raise SnapshotError(f"env {where}: {err}") from None
        return payloads

    # -- Transform API -----------------------------------------------------------------
    def transform_state_spec(self, state_spec: Composite) -> Composite:
        if not self.snapshot_on_step:
            return state_spec
        batch = self.parent.base_env.batch_size if self.parent is not None else state_spec.shape
        state_spec[self.snapshot_key] = Unbounded(
            shape=(*batch, self.snapshot_size), dtype=torch.uint8
        )
        return state_spec

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        if not self.snapshot_on_step:
            return observation_spec
        observation_spec[self.snapshot_key] = Unbounded(
            shape=(*observation_spec.shape, self.snapshot_size), dtype=torch.uint8
        )
        return observation_spec

    def _reset_env_preprocess(self, tensordict: TensorDictBase | None) -> TensorDictBase | None:
        self._pending = self._to_restore(tensordict)
        if self._pending is None:
            return tensordict
        if tensordict is None:
            tensordict = TensorDict(batch_size=self.backend.batch_size)
        return self.backend.restore_before_reset(tensordict, self._pending)

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        pending, self._pending = self._pending, None
        backend = self.backend
        if pending is not None:
            if backend.restores_after_reset:
                self._check_next_to_the_env()
            tensordict_reset = backend.restore_after_reset(tensordict_reset, pending)
        if backend.observes_steps:
            backend.observe(tensordict_reset)
        if self.snapshot_on_step:
            snap = self.snapshot()
            device = tensordict_reset.device
            tensordict_reset.set(self.snapshot_key, snap if device is None else snap.to(device))
        return tensordict_reset

    def _check_next_to_the_env(self) -> None:
        """Refuses a place above other transforms where the backend writes the restored
        observation: the transforms below would not have processed it."""
        below = self.parent.transform if self.parent is not None else None
        below = list(getattr(below, "transforms", [below] if below is not None else []))
        if below:
            names = ", ".join(type(t).__name__ for t in below)
            raise TypeError(
                f"StateRestoreTransform comes after {names} in the stack: a restore would "
                "hand them the raw restored observation unprocessed. Put it first, next to "
                "the base env: env.insert_transform(0, StateRestoreTransform())"
            )

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        if self._observes is None:
            self._observes = self.backend.observes_steps
        if self._observes:
            self.backend.observe(tensordict, next_tensordict)
        if self.snapshot_on_step:
            snap = self.snapshot()
            device = next_tensordict.device
            next_tensordict.set(self.snapshot_key, snap if device is None else snap.to(device))
        return next_tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict


def find_restore_transform(env: EnvBase | None) -> StateRestoreTransform | None:
    """The :class:`StateRestoreTransform` of a transformed env's stack (``None`` if none).

    ``env`` may be a transform's ``parent`` (the stack below that transform).

    Examples:
        >>> from torchrl.envs import GymEnv, StepCounter, TransformedEnv
        >>> env = TransformedEnv(GymEnv("Hopper-v5"), StateRestoreTransform())
        >>> env.append_transform(StepCounter())
        TransformedEnv(...)
        >>> find_restore_transform(env) is env.transform[0]
        True
    """
    if not isinstance(env, TransformedEnv):
        return None
    transform = env.transform
    for t in getattr(transform, "transforms", [transform]):
        if isinstance(t, StateRestoreTransform):
            return t
    return None


def reset_to(
    env: EnvBase,
    snapshots: torch.Tensor,
    tensordict: TensorDictBase | None = None,
    **kwargs: Any,
) -> TensorDictBase:
    """Resets ``env`` to ``snapshots`` through the :class:`StateRestoreTransform` of its
    stack (:meth:`StateRestoreTransform.restore_at_reset`, then ``env.reset``).

    Args:
        env: a transformed env with a :class:`StateRestoreTransform`.
        snapshots: ``uint8 [*batch, snapshot_size]`` (all-zero entries: ordinary resets).
        tensordict: the reset's input (e.g. a ``_reset`` mask), if any.
        **kwargs: passed on to ``env.reset`` (e.g. ``set_state=True``).

    Raises:
        TypeError: ``env`` has no :class:`StateRestoreTransform`.

    Examples:
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> env = TransformedEnv(GymEnv("Hopper-v5"), StateRestoreTransform())
        >>> data = env.rollout(3)
        >>> td = reset_to(env, env.transform.snapshot())
        >>> torch.equal(td["observation"], data[-1]["next", "observation"])
        True
    """
    restore = find_restore_transform(env)
    if restore is None:
        raise TypeError(
            f"env must be a TransformedEnv with a StateRestoreTransform, got {type(env).__name__}"
        )
    restore.restore_at_reset(snapshots)
    return env.reset(tensordict, **kwargs)
