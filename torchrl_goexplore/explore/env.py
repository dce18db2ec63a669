"""The env an exploration kernel steps: any restorable TorchRL env, or a factory of
gymnasium envs batched in a :class:`~torchrl_goexplore.envs.BatchedGymEnv`.

:func:`make_exploration_env` finds the env's restore path (a
:class:`~torchrl_goexplore.envs.StateRestoreTransform` anywhere in the stack, a restore
backend, or sub-envs that snapshot every step) and returns an :class:`ExplorationEnv`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
from tensordict import TensorDictBase
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.batched_envs import BatchedEnvBase

from torchrl_goexplore.envs.atari import frames_per_step, sticky_action_prob
from torchrl_goexplore.envs.backends import TensorStateBackend
from torchrl_goexplore.envs.batched import BatchedGymEnv
from torchrl_goexplore.envs.restore import StateRestoreTransform, find_restore_transform

__all__ = ["EnvSource", "ExplorationEnv", "make_exploration_env", "warn_if_sticky"]


EnvSource = EnvBase | Callable[[], Any]


@dataclass
class ExplorationEnv:
    """A TorchRL env ready for exploration, with how the kernel restores and snapshots it.

    Attributes:
        env: the TorchRL env.
        restore: its :class:`~torchrl_goexplore.envs.StateRestoreTransform`, from which the
            kernel takes snapshots when it needs them; ``None`` when the env writes one on
            every step (``("next", snapshot_key)``, a batched env of restoring sub-envs).
        snapshot_key: the key of the snapshots.
        snapshot_size: their fixed size in bytes.
        entries: rollouts the env runs at once (its batch size; 1 for an unbatched env).
        stepped: the env whose ``step`` :meth:`step` calls: ``env`` itself, or on the fast
            path the :class:`~torchrl_goexplore.envs.BatchedGymEnv` under it, whose one
            transform (the restore, declaring nothing and observing nothing) has nothing
            to do on a step; ``None`` for ``env``.
    """

    env: EnvBase
    restore: StateRestoreTransform | None
    snapshot_key: str
    snapshot_size: int
    entries: int
    stepped: EnvBase | None = None

    def step(self, tensordict: TensorDictBase) -> TensorDictBase:
        """``EnvBase.step``: ``tensordict`` with the step's output under ``"next"``.

        Stepping the batched env below the restore transform skips a ``TransformedEnv``'s
        per-step work (about 0.1 ms a step on a batch of 100 Atari envs).
        """
        return (self.env if self.stepped is None else self.stepped).step(tensordict)

    @property
    def frames_per_step(self) -> int:
        """The frames one env step counts: the emulator's frame skip on Atari (as the paper
        counts frames), times the steps a torchrl ``GymEnv``'s own ``frame_skip`` repeats
        on other envs; 1 where the env's simulators are out of reach."""
        sims = getattr(self.restore.backend, "sims", []) if self.restore is not None else []
        if not sims:
            return 1
        per_sim = frames_per_step(sims[0])
        if per_sim == 1:  # torchrl repeats the step itself for envs other than ALE
            base = self.env.base_env if isinstance(self.env, TransformedEnv) else self.env
            per_sim = int(getattr(base, "frame_skip", 1) or 1)
        return per_sim

    @property
    def unbatched(self) -> bool:
        return tuple(self.env.batch_size) == ()

    @property
    def reset_kwargs(self) -> dict[str, Any]:
        # TorchRL envs with set_state honour a state in the reset input only when asked
        restores_tensors = self.restore is not None and isinstance(
            self.restore.backend, TensorStateBackend
        )
        return {"set_state": True} if restores_tensors else {}


def make_exploration_env(
    create_env_fn: EnvSource,
    num_envs: int = 1,
    env_seed: int | None = None,
    snapshot_size: int | None = None,
) -> ExplorationEnv:
    """Builds (or takes) the env a kernel explores, and finds how to restore it.

    Args:
        create_env_fn: a TorchRL ``EnvBase``, a factory of one, or a factory of gymnasium
            envs (batched in a :class:`~torchrl_goexplore.envs.BatchedGymEnv` of
            ``num_envs`` entries).
        num_envs: entries of the batched env built from a gymnasium factory.
        env_seed: seed of the env's first reset (``set_seed`` on a TorchRL env).
        snapshot_size: fixed snapshot size of a transform added here (a default per
            backend if None).

    Raises:
        TypeError: the env cannot be restored (the message says what would be), or the
            factory returns neither a TorchRL nor a gymnasium env.
        ValueError: an env with more than one batch dimension.

    Examples:
        >>> from torchrl.envs import GymEnv
        >>> explored = make_exploration_env(lambda: GymEnv("Hopper-v5"), env_seed=0)
        >>> explored.entries, explored.restore is not None, explored.snapshot_size > 0
        (1, True, True)
    """
    if isinstance(create_env_fn, EnvBase):
        env = create_env_fn
    elif callable(create_env_fn):
        made = create_env_fn()
        if isinstance(made, gym.Env):
            made.close()
            env = BatchedGymEnv(create_env_fn, num_envs, seed=env_seed)
            env = TransformedEnv(env, StateRestoreTransform(snapshot_size=snapshot_size))
            warn_if_sticky(env.transform)
            restore = env.transform
            idle = not restore.snapshot_on_step and not restore.backend.observes_steps
            return ExplorationEnv(
                env,
                restore,
                "sim_state",
                restore.snapshot_size,
                num_envs,
                stepped=env.base_env if idle else None,
            )
        if not isinstance(made, EnvBase):
            raise TypeError(
                "create_env_fn must return a TorchRL EnvBase or a gymnasium Env, got "
                f"{type(made).__name__}"
            )
        env = made
    else:
        raise TypeError(
            "create_env_fn must be a TorchRL EnvBase or a callable that returns one (or a "
            f"gymnasium Env), got {type(create_env_fn).__name__}"
        )
    if len(env.batch_size) > 1:
        raise ValueError(
            f"envs with one batch dimension or none explore; got batch size {tuple(env.batch_size)}"
        )
    entries = int(env.batch_size[0]) if len(env.batch_size) else 1
    if env_seed is not None:
        env.set_seed(env_seed)
    restore = find_restore_transform(env)
    if restore is None and isinstance(env, BatchedEnvBase):
        spec = env.observation_spec.get("sim_state", None)
        if spec is None:
            raise TypeError(
                f"a {type(env).__name__} explores when its sub-envs write a snapshot on "
                "every step: SerialEnv(n, lambda: TransformedEnv(GymEnv(...), "
                "StateRestoreTransform(snapshot_on_step=True)))"
            )
        return ExplorationEnv(env, None, "sim_state", int(spec.shape[-1]), entries)
    if restore is None:
        restore = StateRestoreTransform(snapshot_size=snapshot_size)
        if isinstance(env, TransformedEnv):
            # next to the base env: every transform of the user's then sees the restored
            # observations, as it sees those of an ordinary reset
            env.insert_transform(0, restore)
        else:
            env = TransformedEnv(env, restore)
    restore.backend  # noqa: B018 - raises here, naming the env, if it has no backend
    warn_if_sticky(restore)
    return ExplorationEnv(env, restore, restore.snapshot_key, restore.snapshot_size, entries)


def warn_if_sticky(restore: StateRestoreTransform) -> None:
    """Warns when the simulators behind ``restore`` repeat actions at random (ALE's sticky
    actions): a restored state then no longer leads where the archive's trajectory says."""
    for sim in getattr(restore.backend, "sims", []):
        prob = sticky_action_prob(sim)
        if prob > 0:
            warnings.warn(
                f"the env repeats actions with probability {prob:g} (ALE's sticky actions, "
                "the v5 default): exploration replays restored states as the archive "
                "recorded them, which sticky actions break; make the env with "
                "repeat_action_probability=0.0 (as AtariExploreEnvFactory does)",
                stacklevel=3,
            )
            return
