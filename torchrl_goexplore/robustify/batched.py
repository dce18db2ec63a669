"""RobustifyBatchedEnv: the training envs and SIL actors of a run in one TorchRL env.

TorchRL's ``SerialEnv`` of ``TransformedEnv`` s builds and merges tensordicts per sub-env,
per transform and per step; with simulators that step in 0.3 ms (ALE) to 0.8 ms (Fetch)
that costs more than the simulation. :class:`RobustifyBatchedEnv` steps the gymnasium envs
in one loop and builds one tensordict of batch size ``[B]`` per step. It runs the step logic
of the transform stack itself, not a copy: per sub-env the
:class:`~torchrl_goexplore.envs.actions.ActionPerturbation` of
:class:`~torchrl_goexplore.envs.actions.StochasticActions`, the
:class:`~torchrl_goexplore.robustify.episodes.DemoStarts` of
:class:`~torchrl_goexplore.robustify.transforms.BackwardStartTransform` and the
:func:`~torchrl_goexplore.robustify.episodes.run_noops` of
:class:`~torchrl_goexplore.robustify.transforms.NoopStart`, seeded as those transforms seed
them, so for the same actions the outputs equal those of the transform stack
(``tests/robustify/test_batched_env.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded
from torchrl.envs import EnvBase, TransformedEnv

from torchrl_goexplore.data.demos import StartSnapshots
from torchrl_goexplore.envs.actions import ActionPerturbation
from torchrl_goexplore.envs.snapshot_backends import find_backend
from torchrl_goexplore.robustify.config import RobustifyConfig
from torchrl_goexplore.robustify.episodes import ROLES, DemoStarts, run_noops, start_settings
from torchrl_goexplore.robustify.single_env import make_train_env
from torchrl_goexplore.robustify.tasks import RobustifyTask
from torchrl_goexplore.robustify.transforms import DEMO_KEYS
from torchrl_goexplore.seeds import stream_seed

__all__ = ["RobustifyBatchedEnv"]

_STATE_KEYS = (
    "demo_id",
    "demo_start",
    "episode_steps",
    "loss_mask",
    "sil_mask",
    "demo_success",
    "demo_action",
    "demo_return",
)


class RobustifyBatchedEnv(EnvBase):
    """``len(roles)`` robustification envs (training envs, SIL actors) of batch size ``[B]``.

    The outputs, keys, specs and per-env random draws are those of ``SerialEnv`` of
    :func:`~torchrl_goexplore.robustify.single_env.make_train_env` (``pipeline=False``) envs with
    the same roles and seeds; wrap it in
    :func:`~torchrl_goexplore.robustify.single_env.shared_transforms` like that stack.

    Args:
        task: the task (its deterministic gymnasium env).
        demos: the demonstrations (only :data:`~torchrl_goexplore.robustify.transforms.
            DEMO_KEYS` are read).
        start_points, virtual_prob: the curriculum's tensors, read at every reset.
        config: the run's settings, with the task's defaults (:meth:`RobustifyConfig.resolved`).
        roles: ``"train"`` or ``"sil"`` per sub-env.
        seeds: the seed of each sub-env (``make_train_env``'s ``seed``).

    Examples:
        >>> import numpy as np
        >>> from torchrl_goexplore.data import ArchiveTrajectory, replay_demonstration
        >>> task = RobustifyTask("corridor", "corridor", corridor={"length": 4})
        >>> code = task.gym_env().code.copy()
        >>> demo = replay_demonstration(
        ...     task.gym_env, ArchiveTrajectory(code, np.array([0, 0, 0, 1.0]), 1.0),
        ...     snapshot_every=1)
        >>> config = RobustifyConfig().resolved(task)
        >>> env = RobustifyBatchedEnv(task, [demo], torch.tensor([3]), torch.tensor([0.0]),
        ...     config, ["train", "sil"], [0, 1])
        >>> td = env.reset()
        >>> td["sil_mask"].tolist(), td["demo_id"].tolist()
        ([False, True], [0, 0])
        >>> env.rand_step(td)["next", "episode_steps"].tolist()
        [1, 1]
    """

    def __init__(
        self,
        task: RobustifyTask,
        demos: list[TensorDictBase],
        start_points: torch.Tensor,
        virtual_prob: torch.Tensor,
        config: RobustifyConfig,
        roles: Sequence[str],
        seeds: Sequence[int],
    ) -> None:
        if not demos:
            raise ValueError("demos must hold at least one demonstration")
        if len(start_points) != len(demos):
            raise ValueError(f"start_points has {len(start_points)} entries for {len(demos)} demos")
        if not roles:
            raise ValueError("roles must name at least one env")
        bad = sorted({r for r in roles if r not in ROLES})
        if bad:
            raise ValueError(f"roles must be one of {ROLES}, got {bad}")
        if len(seeds) != len(roles):
            raise ValueError(f"seeds has {len(seeds)} entries for {len(roles)} roles")
        n = len(roles)
        super().__init__(batch_size=torch.Size([n]), device="cpu")
        self.task, self.config = task, config
        self.roles = list(roles)
        self.start_points, self.virtual_prob = start_points, virtual_prob
        self.demos = [d.select(*DEMO_KEYS, strict=False) for d in demos]
        # one memory of restored starts for all the envs: they run the same simulator
        self.start_states = StartSnapshots(self.demos)
        self._make_specs(task, demos, config, n)
        self.envs = [task.gym_env() for _ in range(n)]
        # where a restore alone starts an episode, a curriculum start skips the reset before
        # it (an ALE reset costs about 17 emulator steps); each env's first reset still runs
        self._restore_skips_reset = [find_backend(e).restore_starts_episode(e) for e in self.envs]
        self._was_reset = [False] * n
        self.starts = [
            DemoStarts(
                demos, role=role, seed=stream_seed(seed, "choices"), **start_settings(config)
            )
            for role, seed in zip(self.roles, seeds, strict=True)
        ]
        self.perturbations = [
            ActionPerturbation(
                config.sticky_prob or 0.0, config.noise_std or 0.0, seed, self._bounds
            )
            for seed in seeds
        ]
        self._noop_rngs = [np.random.default_rng(stream_seed(s, "noops")) for s in seeds]
        self._obs = {
            k: np.zeros(spec.shape, dtype=_np_dtype(spec.dtype))
            for k, spec in self.observation_spec.items()
            if k in self._obs_keys
        }
        self._state = {
            k: np.zeros(spec.shape, dtype=_np_dtype(spec.dtype))
            for k, spec in self.observation_spec.items()
            if k in _STATE_KEYS
        }
        self._reset_seeds: list[int | None] = [None] * n

    # -- setup ---------------------------------------------------------------------
    def _make_specs(
        self, task: RobustifyTask, demos: list[TensorDictBase], config: RobustifyConfig, n: int
    ) -> None:
        """The specs of one env of the transform stack, expanded to ``[n]``."""
        proto: TransformedEnv = make_train_env(
            task, demos[:1], torch.zeros(1, dtype=torch.long), torch.zeros(1), config,
            pipeline=False,
        )  # fmt: skip
        try:
            self.full_observation_spec = proto.full_observation_spec.expand(n).clone()
            self.full_action_spec = proto.full_action_spec.expand(n).clone()
            self.full_reward_spec = proto.full_reward_spec.expand(n).clone()
            self.full_done_spec = proto.full_done_spec.expand(n).clone()
            base_spec = proto.base_env.action_spec
            self._discrete = not base_spec.dtype.is_floating_point
            self._action_dtype = _np_dtype(base_spec.dtype)
            self._bounds = None
            if isinstance(base_spec, Bounded):
                self._bounds = (base_spec.space.low.numpy(), base_spec.space.high.numpy())
        finally:
            proto.close()
        self._obs_keys = [k for k in self.observation_spec.keys() if k not in _STATE_KEYS]

    # -- episode logic -------------------------------------------------------------
    def _write_state(self, b: int) -> None:
        starts, s = self.starts[b], self._state
        e = starts.episode
        s["demo_action"][b], s["demo_return"][b], s["sil_mask"][b] = starts.targets()
        s["loss_mask"][b] = starts.policy_acts()
        s["demo_id"][b] = e.demo
        s["demo_start"][b] = e.start
        s["demo_success"][b] = e.success
        s["episode_steps"][b] = e.steps

    def _store_obs(self, b: int, obs: Any) -> None:
        if isinstance(obs, dict):
            for k in self._obs_keys:
                self._obs[k][b] = obs[k]
        else:
            self._obs[self._obs_keys[0]][b] = obs

    def _reset_one(self, b: int) -> None:
        env = self.envs[b]
        seed, self._reset_seeds[b] = self._reset_seeds[b], None
        self.perturbations[b].reset()
        starts = self.starts[b]
        i0 = starts.begin(self.start_points, float(self.virtual_prob.reshape(-1)[0]))
        restore_alone = i0 is not None and seed is None and self._was_reset[b]
        if not (restore_alone and self._restore_skips_reset[b]):
            obs, _ = env.reset() if seed is None else env.reset(seed=seed)
            self._was_reset[b] = True
        if i0 is not None:
            obs = self.start_states.restore(env, starts.episode.demo, i0)
        elif self.config.noop_max:
            count = int(self._noop_rngs[b].integers(0, self.config.noop_max + 1))
            obs = run_noops(env, count) if count else obs
        self._store_obs(b, obs)
        self._write_state(b)

    def _executed_action(self, b: int, action: np.ndarray, policy_step: bool) -> np.ndarray:
        """The demonstration's action on replayed steps, else the policy's; then sticky
        actions and actuator noise on policy steps."""
        replayed = self.starts[b].replay_action()
        if replayed is not None:
            action = replayed.astype(self._action_dtype, copy=False)
        return self.perturbations[b](action, policy_step)

    # -- EnvBase -------------------------------------------------------------------
    def _output(self, extra: dict[str, torch.Tensor]) -> TensorDictBase:
        data = {k: torch.from_numpy(v.copy()) for k, v in self._obs.items()}
        data.update((k, torch.from_numpy(v.copy())) for k, v in self._state.items())
        data.update(extra)
        return TensorDict(data, batch_size=self.batch_size, device=self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        n = self.batch_size[0]
        mask = None
        if tensordict is not None:
            mask = tensordict.get("_reset", None)
        todo = range(n) if mask is None else np.flatnonzero(mask.reshape(n).numpy())
        for b in todo:
            self._reset_one(int(b))
        false = torch.zeros(n, 1, dtype=torch.bool)
        return self._output({"done": false, "terminated": false.clone(), "truncated": false})

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        n = self.batch_size[0]
        actions = tensordict.get("action").numpy()
        mask = tensordict.get("loss_mask", None)
        masks = np.ones(n, dtype=bool) if mask is None else mask.reshape(n).numpy()
        reward = np.zeros((n, 1), dtype=np.float32)
        terminated = np.zeros((n, 1), dtype=bool)
        truncated = np.zeros((n, 1), dtype=bool)
        for b in range(n):
            action = self._executed_action(b, actions[b], bool(masks[b]))
            obs, r, te, tr, _ = self.envs[b].step(int(action) if self._discrete else action)
            self._store_obs(b, obs)
            reward[b] = r
            terminated[b], truncated[b] = te, tr
        done = terminated | truncated
        for b in range(n):
            if self.starts[b].advance(float(reward[b, 0])):
                truncated[b] = done[b] = True
            self._write_state(b)
        return self._output(
            {
                "reward": torch.from_numpy(reward),
                "done": torch.from_numpy(done),
                "terminated": torch.from_numpy(terminated),
                "truncated": torch.from_numpy(truncated),
            }
        )

    def _set_seed(self, seed: int | None) -> None:
        # the gymnasium envs take their seeds at their next reset
        n = self.batch_size[0]
        self._reset_seeds = [None if seed is None else seed + b for b in range(n)]

    def close(self, *, raise_if_closed: bool = True) -> None:
        for env in self.envs:
            env.close()
        super().close(raise_if_closed=raise_if_closed)


def _np_dtype(dtype: torch.dtype) -> np.dtype:
    return torch.zeros(0, dtype=dtype).numpy().dtype
