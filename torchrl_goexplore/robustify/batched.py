"""RobustifyBatchedEnv: the training envs and SIL actors of a run in one TorchRL env.

TorchRL's ``SerialEnv`` of ``TransformedEnv`` s builds and merges tensordicts per sub-env,
per transform and per step; with simulators that step in 0.3 ms (ALE) to 0.8 ms (Fetch)
that costs more than the simulation. :class:`RobustifyBatchedEnv` steps the gymnasium envs
in one loop and does the work of
:class:`~torchrl_goexplore.envs.actions.StochasticActions`,
:class:`~torchrl_goexplore.robustify.transforms.BackwardStartTransform` and
:class:`~torchrl_goexplore.robustify.transforms.NoopStart` on plain Python and numpy values,
then builds one tensordict of batch size ``[B]`` per step. Each sub-env draws from its own
generators, seeded and used in the same order as those transforms, so for the same actions
the outputs equal those of the transform stack (``tests/robustify/test_batched_env.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded
from torchrl.envs import EnvBase, TransformedEnv

from torchrl_goexplore.data.demos import restore_demo
from torchrl_goexplore.robustify.config import RobustifyConfig
from torchrl_goexplore.robustify.curriculum import VIRTUAL_DEMO, sample_start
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


class _Episode:
    """The episode state of one sub-env (what ``BackwardStartTransform`` keeps)."""

    __slots__ = ("budget", "demo", "i", "score", "start", "steps", "success")

    def __init__(self) -> None:
        self.demo, self.start, self.i, self.score = VIRTUAL_DEMO, 0, 0, 0.0
        self.budget: float = math.inf
        self.success, self.steps = False, 0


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
        bad = sorted({r for r in roles if r not in ("train", "sil")})
        if bad:
            raise ValueError(f"roles must be 'train' or 'sil', got {bad}")
        if len(seeds) != len(roles):
            raise ValueError(f"seeds has {len(seeds)} entries for {len(roles)} roles")
        n = len(roles)
        super().__init__(batch_size=torch.Size([n]), device="cpu")
        self.task, self.config = task, config
        self.roles = list(roles)
        self.start_points, self.virtual_prob = start_points, virtual_prob
        self.demos = [d.select(*DEMO_KEYS, strict=False) for d in demos]
        self._make_specs(task, demos, config, n)
        self._read_demos(demos, config)
        self.envs = [task.gym_env() for _ in range(n)]
        self._action_rngs = [np.random.default_rng(s) for s in seeds]
        self._start_rngs = [np.random.default_rng(stream_seed(s, "choices")) for s in seeds]
        self._noop_rngs = [np.random.default_rng(stream_seed(s, "noops")) for s in seeds]
        self._previous: list[np.ndarray | None] = [None] * n
        self._episodes = [_Episode() for _ in range(n)]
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

    def _read_demos(self, demos: list[TensorDictBase], config: RobustifyConfig) -> None:
        """Per demonstration, numpy copies of what the steps read."""
        self.lengths = [d.batch_size[0] for d in demos]
        self.scores = [d["score"].reshape(-1).double().numpy() for d in demos]
        self.best_final = max(float(s[-1]) for s in self.scores)
        action_dtype = self.observation_spec["demo_action"].dtype
        self._demo_actions = []  # the actions replayed (as the env executes them)
        self._state_actions = []  # the ``demo_action`` entries (SIL targets)
        for d in demos:
            a = d["action"]
            self._demo_actions.append(a.numpy())
            state = a.to(action_dtype)
            if state.is_floating_point():  # keep tanh-policy log-probs finite
                state = state.clamp(-1.0 + 1e-6, 1.0 - 1e-6)
            self._state_actions.append(state.numpy())
        scale = config.reward_multiplier or 1.0
        self._returns = [
            (d["returns"].reshape(d.batch_size[0], -1)[:, 0].double().numpy() * scale).astype(
                np.float32
            )
            for d in demos
        ]

    # -- episode logic -------------------------------------------------------------
    def _policy_acts(self, b: int) -> bool:
        e = self._episodes[b]
        if self.roles[b] == "sil":
            return False
        return e.demo == VIRTUAL_DEMO or e.i >= e.start

    def _write_state(self, b: int) -> None:
        e, s = self._episodes[b], self._state
        d, i = e.demo, e.i
        in_demo = d != VIRTUAL_DEMO and i < self.lengths[d]
        if in_demo:
            s["demo_action"][b] = self._state_actions[d][i]
            s["demo_return"][b] = self._returns[d][i]
        else:
            s["demo_action"][b] = 0
            s["demo_return"][b] = 0.0
        s["loss_mask"][b] = self._policy_acts(b)
        s["sil_mask"][b] = self.roles[b] == "sil" and in_demo
        s["demo_id"][b] = d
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
        obs, _ = env.reset() if seed is None else env.reset(seed=seed)
        self._previous[b] = None
        rng, cfg = self._start_rngs[b], self.config
        sil = self.roles[b] == "sil"
        virtual = 0.0 if sil else float(self.virtual_prob.reshape(-1)[0])
        d, start = sample_start(
            self.start_points, self.lengths, cfg.spread, cfg.later_prob, virtual, rng
        )
        e = self._episodes[b] = _Episode()
        e.demo, e.start = d, start
        if d != VIRTUAL_DEMO:
            if sil:
                i0 = max(0, start - cfg.sil_before)
                budget = min(self.lengths[d], start + cfg.sil_after) - i0 - 1
            else:
                i0 = max(0, start - cfg.warmup)
                budget = self.lengths[d] - i0 + math.floor(math.exp(cfg.extra_coef * rng.random()))
            obs = restore_demo(env, self.demos[d], i0)
            e.i, e.budget = i0, budget
            e.score = float(self.scores[d][i0 - 1]) if i0 > 0 else 0.0
        elif cfg.noop_max:
            noop = 0  # the no-op of the task's action set
            for _ in range(int(self._noop_rngs[b].integers(0, cfg.noop_max + 1))):
                obs, _, terminated, truncated, _ = env.step(noop)
                if terminated or truncated:
                    obs, _ = env.reset()
        self._store_obs(b, obs)
        self._write_state(b)

    def _executed_action(self, b: int, action: np.ndarray, policy_step: bool) -> np.ndarray:
        """The demonstration's action on replayed steps, else the policy's after sticky
        actions and actuator noise (``StochasticActions``)."""
        e = self._episodes[b]
        if not self._policy_acts(b) and e.demo != VIRTUAL_DEMO:
            action = self._demo_actions[e.demo][min(e.i, self.lengths[e.demo] - 1)]
            action = action.astype(self._action_dtype, copy=False)
        if policy_step:
            rng, cfg = self._action_rngs[b], self.config
            previous = self._previous[b]
            if previous is not None and rng.random() < (cfg.sticky_prob or 0.0):
                action = previous
            elif cfg.noise_std and not self._discrete:
                noise = rng.normal(0.0, cfg.noise_std, action.shape).astype(action.dtype)
                action = action + noise
                if self._bounds is not None:
                    action = np.clip(action, *self._bounds)
        self._previous[b] = action = np.array(action)
        return action

    def _after_step(self, b: int, reward: float, done: np.ndarray, truncated: np.ndarray) -> None:
        e = self._episodes[b]
        policy_step = self._policy_acts(b)
        e.score += reward
        e.i += 1
        e.steps += 1
        if e.demo == VIRTUAL_DEMO:
            e.success = e.success or e.score >= self.best_final
        else:
            d, i = e.demo, e.i
            e.budget -= 1
            scores = self.scores[d]
            last = self.lengths[d] - 1
            # past the demo's end (extra steps) the window is clamped to its last steps
            lo = min(max(0, i - 1 - self.config.lag_window), last)
            hi = min(last, i - 1 + self.config.lag_window)
            lagging = policy_step and e.score < float(scores[lo : hi + 1].min())
            e.success = e.success or e.score >= float(scores[-1])
            if e.budget < 0 or lagging:  # Algorithm 2, line 36
                truncated[b] = True
                done[b] = True
        self._write_state(b)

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
            self._after_step(b, float(reward[b, 0]), done, truncated)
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
