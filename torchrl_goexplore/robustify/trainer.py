"""The robustification trainer: backward curriculum + clipped PPO + SIL (Algorithm 2, SI 14-15).

One batched env holds ``num_envs`` training envs and ``num_sil_envs`` SIL actors, each a
``TransformedEnv`` with
:class:`~torchrl_goexplore.robustify.transforms.StochasticActions` (sticky actions / noise on
policy steps), :class:`~torchrl_goexplore.robustify.transforms.BackwardStartTransform`
(starts from the demonstrations, warm-up replay, budget, lag test),
:class:`~torchrl_goexplore.robustify.transforms.NoopStart`, the task's observation
transforms, an episode score, the reward scaling of SI 15.2 and the recurrent-state primers.
An ordinary TorchRL :class:`~torchrl.collectors.Collector` gathers ``[B, T]`` batches; the
trainer reports finished episodes to its
:class:`~torchrl_goexplore.robustify.curriculum.BackwardCurriculum`, copies the new start
points into the tensors the envs read, computes GAE (TorchRL's
:class:`~torchrl.objectives.value.GAE`) from the values the collector recorded
(:func:`next_state_values`) and optimises :class:`~torchrl_goexplore.objectives.PPOSILLoss`
(PPO on the training rows, SIL on the SIL actors' rows), with the recurrent modules in
recurrent mode.

Everything a run needs to go on is in ``checkpoint.pt`` (networks, optimiser, curriculum,
counters), written every ``checkpoint_every_s`` seconds and at the end; a run resumes from it.
It holds only tensors and plain containers and is read with ``weights_only=True``
(:mod:`~torchrl_goexplore.robustify.checkpoint`).
"""

from __future__ import annotations

import functools
import json
import math
import tempfile
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import MemoryMappedTensor, TensorDictBase
from tensordict.nn import TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import (
    Compose,
    GymWrapper,
    InitTracker,
    ParallelEnv,
    RewardScaling,
    RewardSum,
    SerialEnv,
    Transform,
    TransformedEnv,
)
from torchrl.modules import set_recurrent_mode
from torchrl.objectives import ValueEstimators

from torchrl_goexplore.objectives.ppo_sil import PPOSILLoss
from torchrl_goexplore.robustify.checkpoint import (
    CHECKPOINT_VERSION,
    CheckpointError,
    checkpoint_file,
    load_checkpoint,
    save_checkpoint,
)
from torchrl_goexplore.robustify.curriculum import BackwardCurriculum
from torchrl_goexplore.robustify.evaluate import evaluate_policy, summarise_scores
from torchrl_goexplore.robustify.tasks import RobustifyTask
from torchrl_goexplore.robustify.transforms import (
    BackwardStartTransform,
    NoopStart,
    StochasticActions,
    worker_demos,
)

__all__ = [
    "RobustifyConfig",
    "Robustifier",
    "evaluate_actor",
    "make_eval_env",
    "make_loss",
    "make_networks",
    "make_robustify_env",
    "make_train_env",
    "checkpoint_task_and_config",
    "compute_advantages",
    "next_state_values",
    "num_sil_envs",
    "ppo_sil_update",
    "shared_transforms",
    "stale_actor_keys",
]


@dataclass
class RobustifyConfig:
    """Every setting of a robustification run (the paper's values where it gives them).

    ``None`` entries take the task's defaults (:meth:`RobustifyTask.defaults`).
    ``curriculum=False`` is the plain-PPO control: every episode starts from the true start
    (the virtual demonstration) and there are no SIL actors. ``collect_threads`` is the
    torch thread count while collecting (``None``: whatever is set, which the optimisation
    uses): one thread is the fastest for the small per-step batches.
    ``bootstrap_truncated`` is :class:`~torchrl_goexplore.objectives.PPOSILLoss`'s option:
    ``False`` (the published runs' choice) treats the curriculum's budget and lag cuts as
    terminal, ``True`` bootstraps them from their last state.
    """

    num_envs: int = 8
    num_sil_envs: int = 1
    rollout_len: int = 128
    epochs: int = 4
    minibatches: int = 1
    gamma: float | None = None
    lmbda: float = 0.95
    bootstrap_truncated: bool = False
    clip_epsilon: float = 0.1
    clip_value: float = 0.1
    lr: float = 1e-4
    adam_eps: float = 1e-6
    entropy_coeff: float = 1e-5
    critic_coeff: float = 0.5
    l2_coeff: float = 1e-7
    max_grad_norm: float | None = 0.5
    sil_coef: float = 0.1
    sil_value_coef: float = 0.01
    sil_entropy_coef: float = 1e-5
    sil_before: int = 10
    sil_after: int = 32
    warmup: int = 16
    lag_window: int | None = None
    extra_coef: float | None = None
    spread: int | None = None
    threshold: float = 0.1
    later_prob: float = 0.2
    check_every: int | None = None
    half_life: float | None = 20_000
    use_virtual: bool = True
    curriculum: bool = True
    sticky_prob: float | None = None
    noise_std: float | None = None
    noop_max: int | None = None
    reward_c: float | None = None
    reward_multiplier: float | None = None
    success_score: float | None = None
    env_workers: int = 0
    collect_threads: int | None = 1
    eval_every_frames: int | None = None
    eval_episodes: int = 10
    eval_max_steps: int | None = None
    eval_stop_score: float | None = None
    checkpoint_every_s: float = 300.0
    seed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def resolved(self, task: RobustifyTask) -> RobustifyConfig:
        """A copy with the task's defaults filled in."""
        values = asdict(self)
        for key, value in task.defaults().items():
            if key in values and values[key] is None:
                values[key] = value
        return RobustifyConfig(**values)

    def validate(self) -> None:
        for name in ("num_envs", "rollout_len", "epochs", "minibatches"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.num_sil_envs < 0:
            raise ValueError(f"num_sil_envs must be >= 0, got {self.num_sil_envs}")
        if self.minibatches > self.num_envs:
            raise ValueError(
                f"minibatches ({self.minibatches}) must be <= num_envs ({self.num_envs}): "
                "minibatches split the envs, keeping whole sequences"
            )
        if self.lr <= 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")


@dataclass(eq=False)  # hashed by identity: SerialEnv puts its factories in a set
class _EnvFactory:
    """Picklable builder of one training / SIL env (for ``ParallelEnv`` workers), without
    the shared pipeline (:func:`shared_transforms`) that runs once on the batched env.
    ``demos`` are the workers' copies (:func:`~torchrl_goexplore.robustify.transforms.
    worker_demos`): a worker receives only the entries it reads."""

    task: RobustifyTask
    demos: list[Any]
    start_points: torch.Tensor
    virtual_prob: torch.Tensor
    config: RobustifyConfig
    role: str
    seed: int

    def __call__(self) -> TransformedEnv:
        return make_train_env(
            self.task,
            self.demos,
            self.start_points,
            self.virtual_prob,
            self.config,
            role=self.role,
            seed=self.seed,
            pipeline=False,
        )


def shared_transforms(
    task: RobustifyTask, config: RobustifyConfig | None = None, training: bool = True
) -> list[Transform]:
    """The transforms that act on every env alike: observation pipeline, ``is_init``,
    the episode score, the training reward scale and the recurrent-state primers.

    They hold no per-env state beyond what partial resets handle, so the trainer and the
    evaluation run them once on the batched env rather than in each of its envs (fewer
    transform calls per step).
    """
    _, _, primers = task.make_networks()
    transforms: list[Transform] = [*task.obs_transforms(), InitTracker()]
    if training:
        transforms.append(RewardSum(in_keys=["reward"], out_keys=["episode_score"]))
        multiplier = config.reward_multiplier if config is not None else None
        if multiplier and multiplier != 1.0:
            transforms.append(RewardScaling(loc=0.0, scale=multiplier))
    return transforms + primers


def make_train_env(
    task: RobustifyTask,
    demos: list[TensorDictBase],
    start_points: torch.Tensor,
    virtual_prob: torch.Tensor,
    config: RobustifyConfig,
    *,
    role: str = "train",
    seed: int = 0,
    pipeline: bool = True,
) -> TransformedEnv:
    """One training (``role="train"``) or SIL (``role="sil"``) env of the trainer.

    ``pipeline=False`` leaves out :func:`shared_transforms` (for envs that a batched env
    wrapped in those transforms holds).
    """
    base = GymWrapper(task.gym_env(), categorical_action_encoding=True)
    transforms = [
        StochasticActions(config.sticky_prob or 0.0, config.noise_std or 0.0, seed=seed),
        BackwardStartTransform(
            demos,
            start_points,
            virtual_prob,
            warmup=config.warmup,
            lag_window=config.lag_window,
            extra_coef=config.extra_coef,
            spread=config.spread,
            later_prob=config.later_prob,
            role=role,
            sil_before=config.sil_before,
            sil_after=config.sil_after,
            return_scale=config.reward_multiplier or 1.0,
            seed=seed + 7919,
        ),
    ]
    if config.noop_max:
        transforms.append(NoopStart(config.noop_max, seed=seed + 104729))
    if pipeline:
        transforms += shared_transforms(task, config)
    return TransformedEnv(base, Compose(*transforms))


def make_eval_env(
    task: RobustifyTask, config: RobustifyConfig, seed: int = 0, pipeline: bool = True
) -> TransformedEnv:
    """One evaluation env: true start, the task's stochasticity, raw (unscaled) rewards.

    ``pipeline=False`` leaves out :func:`shared_transforms` (see :func:`make_train_env`).
    """
    base = GymWrapper(task.gym_env(evaluation=True), categorical_action_encoding=True)
    transforms: list[Any] = []
    if task.kind != "atari":  # Atari evaluation uses ALE's own sticky actions
        transforms.append(
            StochasticActions(config.sticky_prob or 0.0, config.noise_std or 0.0, seed=seed)
        )
    if config.noop_max:
        transforms.append(NoopStart(config.noop_max, seed=seed + 1))
    if pipeline:
        transforms += shared_transforms(task, training=False)
    env = TransformedEnv(base, Compose(*transforms))
    env.set_seed(seed)
    return env


def evaluate_actor(
    task: RobustifyTask,
    config: RobustifyConfig,
    actor: nn.Module,
    episodes: int,
    *,
    num_envs: int = 10,
    max_steps: int | None = None,
    stop_score: float | None = None,
    seed: int = 12345,
    deterministic: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Plays ``episodes`` episodes of ``actor`` from the true start in ``num_envs``
    evaluation envs (:func:`make_eval_env`) and summarises the scores.

    With ``deterministic`` the actor plays its distribution's mode; the env's actuator
    noise (sticky actions, Gaussian noise, no-ops) applies either way.
    """
    n = max(1, min(num_envs, episodes))
    fns = [functools.partial(make_eval_env, task, config, seed + i, False) for i in range(n)]
    env = TransformedEnv(SerialEnv(n, fns), Compose(*shared_transforms(task, training=False)))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=episodes, unit="episode", desc="evaluate")
    try:
        scores, lengths = evaluate_policy(
            env,
            actor,
            episodes,
            max_steps=max_steps,
            stop_score=stop_score,
            deterministic=deterministic,
            progress=bar,
        )
    finally:
        env.close()
        if bar is not None:
            bar.close()
    return summarise_scores(scores, config.success_score, lengths)


def next_state_values(
    batch: TensorDictBase,
    critic: nn.Module,
    *,
    bootstrap_truncated: bool = False,
    value_key: str = "state_value",
) -> torch.Tensor:
    """``V(s_{t+1})`` for every step of a ``[B, T]`` batch, mostly from recorded values.

    A recurrent critic's value of a state depends on its hidden state, which the collector
    recorded with the value (``value_key``) of each state it acted from; rerunning the critic
    over the batch would need the whole sequence. So the next value of step ``t`` is the
    recorded value of step ``t + 1``, and the critic runs (one step, from the hidden state
    stored beside the next state) only where that is not the next state's value: at the
    last step, and, with ``bootstrap_truncated``, at the steps whose episode was truncated
    (step ``t + 1`` then holds the reset state). Other episode ends are terminal, so their
    next value is never used.

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl.modules import ValueOperator
        >>> critic = ValueOperator(nn.Linear(2, 1), in_keys=["observation"])
        >>> batch = TensorDict({"observation": torch.zeros(1, 3, 2),
        ...     "state_value": torch.tensor([[[1.0], [2.0], [3.0]]]),
        ...     "next": {"observation": torch.zeros(1, 3, 2),
        ...              "truncated": torch.zeros(1, 3, 1, dtype=torch.bool)}}, [1, 3])
        >>> next_state_values(batch, critic)[0, :2].squeeze(-1).tolist()
        [2.0, 3.0]
    """
    value = batch.get(value_key)
    nxt = batch.get("next")
    evaluate = torch.zeros(batch.shape, dtype=torch.bool, device=value.device)
    evaluate[:, -1] = True
    if bootstrap_truncated:
        truncated = nxt.get("truncated", None)
        if truncated is not None:
            evaluate |= truncated.reshape(batch.shape)
    states = nxt[evaluate].clone()
    if "is_init" not in states.keys():
        states.set("is_init", torch.zeros(*states.shape, 1, dtype=torch.bool))
    with torch.no_grad():
        computed = critic(states).get(value_key)
    next_value = torch.cat([value[:, 1:], torch.zeros_like(value[:, :1])], 1)
    next_value[evaluate] = computed.to(next_value.dtype)
    return next_value


def collection_policy(actor: nn.Module, critic: nn.Module) -> TensorDictSequential:
    """The actor followed by the part of the critic it does not already compute.

    When the critic starts with modules of the actor (a shared torso and GRU), those are
    skipped so that collection runs them once.
    """
    shared = {id(m) for m in actor.modules()}
    parts = list(critic.module) if isinstance(critic, TensorDictSequential) else [critic]
    while parts and id(parts[0]) in shared:
        parts.pop(0)
    return TensorDictSequential(actor, *parts)


def num_sil_envs(config: RobustifyConfig) -> int:
    """The SIL actors a run has: none without the SIL loss or in the plain-PPO control."""
    return config.num_sil_envs if config.sil_coef > 0 and config.curriculum else 0


def make_robustify_env(
    task: RobustifyTask,
    demos: list[TensorDictBase],
    start_points: torch.Tensor,
    virtual_prob: torch.Tensor,
    config: RobustifyConfig,
) -> TransformedEnv:
    """The batched env of a robustification run: ``config.num_envs`` training envs then
    :func:`num_sil_envs` SIL actors (:func:`make_train_env`), in a ``SerialEnv`` or, with
    ``config.env_workers``, a ``ParallelEnv``, wrapped in :func:`shared_transforms`.

    The envs start episodes from ``start_points`` / ``virtual_prob`` (the curriculum's, read
    at every reset: give memory-mapped tensors to worker processes) and receive only the
    demonstration entries they read (:func:`~torchrl_goexplore.robustify.transforms.
    worker_demos`). ``config`` must hold the task's defaults (:meth:`RobustifyConfig.
    resolved`).

    Examples:
        >>> import numpy as np
        >>> from torchrl_goexplore.data import ArchiveTrajectory, replay_demonstration
        >>> task = RobustifyTask("corridor", "corridor", corridor={"length": 4})
        >>> code = task.gym_env().code.copy()
        >>> demo = replay_demonstration(
        ...     task.gym_env, ArchiveTrajectory(code, np.array([0, 0, 0, 1.0]), 1.0),
        ...     snapshot_every=1)
        >>> config = RobustifyConfig(num_envs=2, num_sil_envs=1).resolved(task)
        >>> env = make_robustify_env(task, [demo], torch.tensor([3]), torch.tensor([0.0]), config)
        >>> env.batch_size, env.reset()["sil_mask"].tolist()
        (torch.Size([3]), [False, False, True])
        >>> env.close()
    """
    roles = ["train"] * config.num_envs + ["sil"] * num_sil_envs(config)
    lean = worker_demos(demos)
    fns = [
        _EnvFactory(task, lean, start_points, virtual_prob, config, role, config.seed * 1000 + i)
        for i, role in enumerate(roles)
    ]
    if config.env_workers > 0:
        batched = ParallelEnv(len(fns), fns, num_threads=1)
    else:
        batched = SerialEnv(len(fns), fns)
    return TransformedEnv(batched, Compose(*shared_transforms(task, config)))


def make_networks(task: RobustifyTask) -> tuple[nn.Module, nn.Module, TensorDictSequential]:
    """The task's actor and critic and the collection policy (:func:`collection_policy`).

    Examples:
        >>> actor, critic, policy = make_networks(RobustifyTask("corridor", "corridor"))
        >>> "state_value" in policy.out_keys
        True
    """
    actor, critic, _ = task.make_networks()
    return actor, critic, collection_policy(actor, critic)


def make_loss(actor: nn.Module, critic: nn.Module, config: RobustifyConfig) -> PPOSILLoss:
    """:class:`~torchrl_goexplore.objectives.PPOSILLoss` with ``config``'s weights, the SIL
    keys of the SIL actors (``demo_action``, ``demo_return``) and TorchRL's GAE on the
    values recorded during collection (``value_network=None``; the trainer fills
    ``("next", "state_value")`` with :func:`next_state_values`).

    Raises:
        ValueError: ``config.gamma`` is not set (resolve the config with the task first).

    Examples:
        >>> task = RobustifyTask("corridor", "corridor")
        >>> actor, critic, _ = make_networks(task)
        >>> loss = make_loss(actor, critic, RobustifyConfig().resolved(task))
        >>> loss.tensor_keys.returns, loss.value_estimator.value_network is None
        ('demo_return', True)
    """
    if config.gamma is None:
        raise ValueError("config.gamma is None: resolve the config first (config.resolved(task))")
    loss = PPOSILLoss(
        actor,
        critic,
        clip_epsilon=config.clip_epsilon,
        clip_value=config.clip_value,
        entropy_coeff=config.entropy_coeff,
        critic_coeff=config.critic_coeff,
        l2_coeff=config.l2_coeff,
        sil_coef=config.sil_coef,
        sil_value_coef=config.sil_value_coef,
        sil_entropy_coef=config.sil_entropy_coef,
        gamma=config.gamma,
        lmbda=config.lmbda,
        bootstrap_truncated=config.bootstrap_truncated,
    )
    loss.set_keys(sil_action="demo_action", returns="demo_return")
    loss.make_value_estimator(
        ValueEstimators.GAE, gamma=config.gamma, lmbda=config.lmbda, value_network=None
    )
    return loss


def stale_actor_keys(actor: nn.Module) -> list[str]:
    """Root entries the actor computes on the way to its action (features, logits): drop
    them from collected batches so that the loss recomputes them with the current weights."""
    return [
        k
        for k in getattr(actor, "out_keys", [])
        if isinstance(k, str) and k != "action" and not k.endswith("log_prob")
    ]


def compute_advantages(batch: TensorDictBase, loss: PPOSILLoss, critic: nn.Module) -> None:
    """GAE (the loss's TorchRL estimator) in place, from the values the collector recorded
    (:func:`next_state_values` fills the next-state values)."""
    key = loss.tensor_keys.value
    next_value = next_state_values(
        batch, critic, bootstrap_truncated=loss.bootstrap_truncated, value_key=key
    )
    batch.set(("next", key), next_value)
    loss.value_estimator(batch)


def ppo_sil_update(
    loss: PPOSILLoss,
    optimizer: torch.optim.Optimizer,
    batch: TensorDictBase,
    num_envs: int,
    epochs: int = 4,
    minibatches: int = 1,
    max_grad_norm: float | None = 0.5,
) -> dict[str, float]:
    """PPO on the batch's first ``num_envs`` rows (the training envs, split into
    ``minibatches`` groups of whole rows, which keeps the GRU sequences), SIL on the rest
    (the SIL actors), ``epochs`` times; returns the mean of each loss term.

    The batch must hold the advantages (:func:`compute_advantages`).
    """
    ppo_rows = batch[:num_envs]
    sil_rows = batch[num_envs:] if batch.shape[0] > num_envs else None
    totals: dict[str, float] = {}
    splits = np.array_split(np.arange(num_envs), minibatches)
    count = 0
    with set_recurrent_mode(True):
        for _ in range(epochs):
            for rows in splits:
                rows_td = ppo_rows if len(splits) == 1 else ppo_rows[torch.as_tensor(rows)]
                losses = loss(rows_td, sil_rows)
                total = sum(v for k, v in losses.items() if k.startswith("loss_"))
                optimizer.zero_grad()
                total.backward()
                if max_grad_norm:
                    nn.utils.clip_grad_norm_(loss.parameters(), max_grad_norm)
                optimizer.step()
                for k, v in losses.items():
                    totals[k] = totals.get(k, 0.0) + float(v.detach().mean())
                count += 1
    return {k: v / count for k, v in totals.items()}


def checkpoint_task_and_config(
    state: dict[str, Any], file: str | Path
) -> tuple[RobustifyTask, RobustifyConfig]:
    """The task and config stored in a loaded checkpoint.

    Raises:
        CheckpointError: they are not a task's and a config's entries (named with ``file``).
    """
    try:
        task = RobustifyTask(**state["task"])
        config = RobustifyConfig(**state["config"])
    except (TypeError, ValueError) as err:
        message = str(err).strip().splitlines()[0][:200] if str(err).strip() else ""
        raise CheckpointError(
            f"{file}: the checkpoint's task or config is not one of this package "
            f"({type(err).__name__}: {message}); give the output folder of a "
            "`goexplore robustify` run"
        ) from None
    return task, config


class Robustifier:
    """Trains a policy from demonstrations with the backward curriculum, PPO and SIL.

    Args:
        task: the task (envs, observation pipeline, networks).
        demos: the demonstrations (``TensorDict[T]`` each, from a
            :class:`~torchrl_goexplore.data.DemoBuffer`).
        config: the run's settings.
        out: folder of the checkpoint, logs and plots (nothing is written when None).
        logger: a TorchRL logger (a ``CSVLogger`` under ``out`` by default).

    Examples:
        >>> import numpy as np
        >>> from torchrl_goexplore.data import replay_demonstration
        >>> from torchrl_goexplore.data.extract import ArchiveTrajectory
        >>> task = RobustifyTask("corridor", "corridor", corridor={"length": 4})
        >>> env = task.gym_env()
        >>> traj = ArchiveTrajectory(env.code.copy(), np.array([0, 0, 0, 1.0]), 1.0)
        >>> demo = replay_demonstration(task.gym_env, traj, snapshot_every=1)
        >>> config = RobustifyConfig(num_envs=2, num_sil_envs=1, rollout_len=16)
        >>> trainer = Robustifier(task, [demo], config)
        >>> stats = trainer.train(frames=96)  # 2 batches of (2 + 1 SIL) envs x 16 steps
        >>> trainer.frames
        96
        >>> trainer.close()
    """

    def __init__(
        self,
        task: RobustifyTask,
        demos: list[TensorDictBase],
        config: RobustifyConfig | None = None,
        out: str | Path | None = None,
        logger: Any = None,
    ) -> None:
        if not demos:
            raise ValueError("demos must hold at least one demonstration")
        self.task = task
        self.config = (config or RobustifyConfig()).resolved(task)
        self.config.validate()
        self.demos = demos
        cfg = self.config
        torch.manual_seed(cfg.seed)
        self.out = Path(out) if out is not None else None
        self.curriculum = BackwardCurriculum(
            [d.batch_size[0] for d in demos],
            spread=cfg.spread,
            threshold=cfg.threshold,
            later_prob=cfg.later_prob,
            check_every=cfg.check_every,
            half_life=cfg.half_life,
            use_virtual=cfg.use_virtual,
            seed=cfg.seed,
        )
        self._shared_dir = None
        self.start_points = self._shared(self.curriculum.start_points.clone(), "start_points")
        self.virtual_prob = self._shared(torch.tensor([self._virtual_prob()]), "virtual_prob")
        self.actor, self.critic, self.policy = make_networks(task)
        self.loss = make_loss(self.actor, self.critic, cfg)
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=cfg.lr, eps=cfg.adam_eps)
        self.num_sil = num_sil_envs(cfg)
        self.env = make_robustify_env(task, demos, self.start_points, self.virtual_prob, cfg)
        self.collector = Collector(
            self.env,
            self.policy,
            frames_per_batch=self.env.batch_size[0] * cfg.rollout_len,
            total_frames=-1,
        )
        self._iterator: Any = None
        self.frames = 0
        self.policy_frames = 0
        self.seconds = 0.0
        self.iterations = 0
        self.collect_seconds = 0.0
        self.optim_seconds = 0.0
        self.history: list[dict[str, Any]] = []
        self.evaluations: list[dict[str, Any]] = []
        self.episode_scores: list[float] = []
        self._last_checkpoint = time.monotonic()
        self.logger = logger
        if self.logger is None and self.out is not None:
            from torchrl.record.loggers import CSVLogger

            self.out.mkdir(parents=True, exist_ok=True)
            self.logger = CSVLogger("robustify", log_dir=str(self.out))

    # -- setup ---------------------------------------------------------------------
    def _shared(self, tensor: torch.Tensor, name: str) -> torch.Tensor:
        """A tensor the env workers read and the trainer writes.

        Worker processes get file-backed memory maps (``ParallelEnv`` pickles its env
        factories by value, which would copy a shared-memory tensor); in-process envs
        share the tensor itself.
        """
        if self.config.env_workers <= 0:
            return tensor
        if self._shared_dir is None:
            self._shared_dir = tempfile.TemporaryDirectory(prefix="goexplore-curriculum-")
        path = Path(self._shared_dir.name) / f"{name}.memmap"
        return MemoryMappedTensor.from_tensor(tensor, filename=path)

    def _virtual_prob(self) -> float:
        return self.curriculum.virtual_prob() if self.config.curriculum else 1.0

    # -- training ------------------------------------------------------------------
    def train(
        self,
        frames: int | None = None,
        minutes: float | None = None,
        progress: bool = False,
    ) -> dict[str, Any]:
        """Trains until ``frames`` more env steps or ``minutes`` more minutes (either)."""
        if frames is None and minutes is None:
            raise ValueError("give frames or minutes (or both)")
        target = self.frames + frames if frames is not None else math.inf
        deadline = time.monotonic() + 60.0 * minutes if minutes is not None else math.inf
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=None if frames is None else frames, unit="frame", desc="robustify")
        stats: dict[str, Any] = {}
        while self.frames < target and time.monotonic() < deadline:
            t0 = time.monotonic()
            batch = self._collect()
            t1 = time.monotonic()
            self._report_outcomes(batch)
            stats = self._optimise(batch)
            t2 = time.monotonic()
            self.collect_seconds += t1 - t0
            self.optim_seconds += t2 - t1
            self.seconds += t2 - t0
            n = batch.numel()
            self.frames += n
            self.policy_frames += int(batch.get("loss_mask").sum())
            self.iterations += 1
            stats.update(self._curriculum_stats())
            stats.update(
                frames=self.frames,
                collect_fps=n / max(t1 - t0, 1e-9),
                optim_fps=n / max(t2 - t1, 1e-9),
            )
            self.history.append(stats)
            self._log(stats)
            if bar is not None:
                bar.update(n)
                bar.set_postfix(
                    start=",".join(str(int(s)) for s in self.curriculum.start_points[:4]),
                    pv=f"{self.virtual_prob.item():.2f}",
                )
            if self._eval_due(n):
                self.evaluate(self.config.eval_episodes)
            if self.out is not None and (
                time.monotonic() - self._last_checkpoint >= self.config.checkpoint_every_s
            ):
                self.save()
        if bar is not None:
            bar.close()
        if self.out is not None:
            self.save()
        return stats

    def _collect(self) -> TensorDictBase:
        # the per-step batches are small: extra threads cost more than they give there
        if self._iterator is None:
            self._iterator = iter(self.collector)
        threads = torch.get_num_threads()
        if self.config.collect_threads:
            torch.set_num_threads(self.config.collect_threads)
        try:
            return next(self._iterator)
        finally:
            torch.set_num_threads(threads)

    def _eval_due(self, n: int) -> bool:
        every = self.config.eval_every_frames
        return bool(every) and (self.frames // every) != ((self.frames - n) // every)

    def _report_outcomes(self, batch: TensorDictBase) -> None:
        """Reports every finished training episode of the batch to the curriculum."""
        self.episode_scores += self.curriculum.report_batch(batch, self.config.num_envs)
        self.start_points.copy_(self.curriculum.start_points)
        self.virtual_prob.fill_(self._virtual_prob())

    def _optimise(self, batch: TensorDictBase) -> dict[str, Any]:
        cfg = self.config
        batch = batch.exclude(*stale_actor_keys(self.actor))
        compute_advantages(batch, self.loss, self.critic)
        return ppo_sil_update(
            self.loss,
            self.optimizer,
            batch,
            cfg.num_envs,
            epochs=cfg.epochs,
            minibatches=cfg.minibatches,
            max_grad_norm=cfg.max_grad_norm,
        )

    def _curriculum_stats(self) -> dict[str, Any]:
        starts = self.curriculum.start_points.double()
        lengths = self.curriculum.lengths.double()
        stats = {
            "start_mean": float(starts.mean()),
            "start_fraction": float((starts / lengths).mean()),
            "virtual_prob": float(self.virtual_prob),
        }
        for d, s in enumerate(self.curriculum.start_points.tolist()[:10]):
            stats[f"start_{d}"] = s
        if self.episode_scores:
            stats["virtual_score"] = float(np.mean(self.episode_scores[-20:]))
        return stats

    def _log(self, stats: dict[str, Any]) -> None:
        if self.logger is None:
            return
        for key, value in stats.items():
            if isinstance(value, (int, float)) and key != "frames":
                self.logger.log_scalar(key, float(value), step=self.frames)

    # -- evaluation ----------------------------------------------------------------
    def evaluate(
        self,
        episodes: int = 100,
        num_envs: int = 10,
        max_steps: int | None = None,
        stop_score: float | None = None,
        seed: int = 12345,
        progress: bool = False,
    ) -> dict[str, Any]:
        """Episodes from the true start under the task's stochasticity; logs the result."""
        cfg = self.config
        summary = evaluate_actor(
            self.task,
            cfg,
            self.actor,
            episodes,
            num_envs=num_envs,
            max_steps=max_steps or cfg.eval_max_steps,
            stop_score=stop_score if stop_score is not None else cfg.eval_stop_score,
            seed=seed,
            progress=progress,
        )
        summary["frames"] = self.frames
        self.evaluations.append({k: v for k, v in summary.items() if k != "scores"})
        if self.logger is not None:
            self.logger.log_scalar("eval_mean_score", summary["mean_score"], step=self.frames)
            if "success_rate" in summary:
                self.logger.log_scalar("eval_success_rate", summary["success_rate"], self.frames)
        return summary

    # -- checkpoints ---------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "version": CHECKPOINT_VERSION,
            "task": self.task.to_dict(),
            "config": asdict(self.config),
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "curriculum": self.curriculum.state_dict(),
            "counters": {
                "frames": self.frames,
                "policy_frames": self.policy_frames,
                "seconds": self.seconds,
                "iterations": self.iterations,
                "collect_seconds": self.collect_seconds,
                "optim_seconds": self.optim_seconds,
            },
            "history": self.history,
            "evaluations": self.evaluations,
            "episode_scores": self.episode_scores,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        # the loss shares the actor's and critic's parameters
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        for group in self.optimizer.param_groups:  # a resumed run may set a new rate
            group["lr"] = self.config.lr
        self.curriculum.load_state_dict(state["curriculum"])
        for key, value in state["counters"].items():
            setattr(self, key, value)
        self.history = list(state["history"])
        self.evaluations = list(state["evaluations"])
        self.episode_scores = list(state["episode_scores"])
        self.start_points.copy_(self.curriculum.start_points)
        self.virtual_prob.fill_(self._virtual_prob())

    def save(self, path: str | Path | None = None) -> Path:
        """Writes ``checkpoint.pt`` (atomically), ``summary.json`` and the plots."""
        folder = Path(path) if path is not None else self.out
        if folder is None:
            raise ValueError("no output folder: give path or construct with out=")
        folder.mkdir(parents=True, exist_ok=True)
        save_checkpoint(self.state_dict(), folder / "checkpoint.pt")
        (folder / "summary.json").write_text(json.dumps(self.summary(), indent=1))
        from torchrl_goexplore.plot import plot_robustify

        plot_robustify(self.history, self.evaluations, folder, self.curriculum.lengths.tolist())
        self._last_checkpoint = time.monotonic()
        return folder / "checkpoint.pt"

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        demos: list[TensorDictBase],
        out: str | Path | None = None,
        **config_overrides: Any,
    ) -> Robustifier:
        """Rebuilds a trainer from ``checkpoint.pt`` (a file or its folder).

        Raises:
            CheckpointError: the checkpoint cannot be read or does not fit ``demos``
                (see :func:`~torchrl_goexplore.robustify.checkpoint.load_checkpoint`).
        """
        names = {f.name for f in fields(RobustifyConfig)}
        unknown = set(config_overrides) - names
        if unknown:
            raise ValueError(f"unknown config entries {sorted(unknown)}; allowed: {sorted(names)}")
        state = load_checkpoint(path)
        file = checkpoint_file(path)
        task, config = checkpoint_task_and_config(state, file)
        config = RobustifyConfig(**{**asdict(config), **config_overrides})
        trainer = cls(task, demos, config, out=out if out is not None else file.parent)
        try:
            trainer.load_state_dict(state)
        except (KeyError, ValueError, TypeError, RuntimeError) as err:
            trainer.close()
            message = str(err).strip().splitlines()[0][:200] if str(err).strip() else ""
            raise CheckpointError(
                f"{file}: the checkpoint does not fit this run or its demonstrations "
                f"({type(err).__name__}: {message}); resume with the demonstrations it was "
                "trained on"
            ) from None
        return trainer

    def summary(self) -> dict[str, Any]:
        cur = self.curriculum
        return {
            "task": self.task.to_dict(),
            "config": asdict(self.config),
            "frames": self.frames,
            "policy_frames": self.policy_frames,
            "seconds": self.seconds,
            "frames_per_second": self.frames / max(self.seconds, 1e-9),
            "collect_frames_per_second": self.frames / max(self.collect_seconds, 1e-9),
            "optim_frames_per_second": self.frames / max(self.optim_seconds, 1e-9),
            "iterations": self.iterations,
            "demo_lengths": cur.lengths.tolist(),
            "start_points": cur.start_points.tolist(),
            "reached_start": cur.done(),
            "virtual_prob": float(self.virtual_prob),
            "recent_virtual_score": (
                float(np.mean(self.episode_scores[-20:])) if self.episode_scores else None
            ),
            "evaluations": self.evaluations,
        }

    def close(self) -> None:
        self.collector.shutdown()
        if not self.env.is_closed:
            self.env.close()
        if self._shared_dir is not None:
            self._shared_dir.cleanup()
