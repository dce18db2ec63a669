"""The goal env of policy-based Go-Explore: the task's env with the goal-conditioned episode.

The batch is one :class:`~torchrl_goexplore.envs.batched.BatchedGymEnv` of the task's
deterministic gymnasium envs (:meth:`Task.goal_env <torchrl_goexplore.tasks.Task.goal_env>`:
an ALE game with its screen and RAM, a robot maze), the exploring envs then the SIL actors,
with these transforms, in order, each keeping a state per env:

1. :class:`~torchrl_goexplore.envs.actions.ExecutedAction` (the action the
   env executed);
2. :class:`~torchrl_goexplore.envs.actions.StochasticActions` (sticky actions 0.25
   on every step);
3. a :class:`~torchrl.envs.RewardSum` of the game reward (``episode_score``: the archive's
   score, before any goal reward);
4. :class:`~torchrl_goexplore.policy_explore.transforms.GoalSelector` (the final goal);
5. :class:`~torchrl_goexplore.policy_explore.goals.transforms.GoalRewardTransform`
   (sub-goals, ``r^g`` / ``r^G`` on the clipped game reward, the entropy temperature, the
   no-progress end);
6. :class:`~torchrl_goexplore.policy_explore.exploring.ExplorationMode` (RANDSELECT,
   random actions, exploration goals);
7. the task's observation transforms (:meth:`Task.goal_obs_transforms
   <torchrl_goexplore.tasks.Task.goal_obs_transforms>`: the frames at half resolution on
   Atari, the concatenated ``observation_vector`` on a maze);
8. :class:`~torchrl_goexplore.policy_explore.sil.TrajectoryReplay`: in a SIL actor
   (``role="sil"``) it replays the stored actions of an archive cell (no sticky actions,
   no random exploration); in an exploring env it only writes ``sil_mask`` False;

then the task's transforms over an episode's steps (the Atari frame stack),
:class:`~torchrl.envs.InitTracker` and the GRU primer of the network. The plain-PPO control
(``config.plain_ppo``) has :class:`~torchrl_goexplore.policy_explore.plain.FixedGoal` in
place of 4-6 and no replay (8): the same entries, one goal, the game reward alone.
Env ``i`` draws from its own generators (seeded from its seed as a lone env's are), so
the batch gives what a ``SerialEnv`` of lone envs (:func:`make_one_goal_env`) would, with
the TorchRL work of one tensordict per step instead of one per env and transform. The
transforms read the trainer's archive: in its process, or, split over collector workers
(:func:`goal_env_factories`), each worker's copy of it, which the
:class:`~torchrl_goexplore.collectors.RolloutCollector` loads before every batch.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import torch
from torchrl.envs import (
    Compose,
    GymWrapper,
    InitTracker,
    RewardSum,
    Transform,
    TransformedEnv,
)

from torchrl_goexplore.envs.actions import ExecutedAction, StochasticActions
from torchrl_goexplore.envs.batched import BatchedGymEnv
from torchrl_goexplore.policy_explore.config import PolicyExploreConfig
from torchrl_goexplore.policy_explore.exploring import ExplorationMode
from torchrl_goexplore.policy_explore.goals.archive import PolicyArchive
from torchrl_goexplore.policy_explore.goals.transforms import GoalRewardTransform
from torchrl_goexplore.policy_explore.plain import FixedGoal
from torchrl_goexplore.policy_explore.sil import TrajectoryReplay, draw_sil_goal
from torchrl_goexplore.policy_explore.tasks import make_cells, run_task
from torchrl_goexplore.policy_explore.transforms import GoalSelector
from torchrl_goexplore.seeds import stream_seed, worker_seed

__all__ = ["ROLES", "goal_env_factories", "make_goal_env", "make_one_goal_env"]

#: What an env of the batch does: explore (return and explore) or replay (a SIL actor).
ROLES = ("explore", "sil")


def _goal_transforms(
    config: PolicyExploreConfig,
    archive: PolicyArchive,
    roles: Sequence[str],
    seeds: Sequence[int],
    fixed_goal: int | None,
    sticky_prob: float | None,
) -> list[Transform]:
    """The goal transforms of envs with ``roles`` and ``seeds`` (one env each), in order."""
    unknown = sorted(set(roles) - set(ROLES))
    if unknown:
        raise ValueError(f"role must be one of {ROLES}, got {unknown[0]!r}")
    sil = [role == "sil" for role in roles]
    task = run_task(config)
    cells = make_cells(config.cells, config.env_id)
    sticky = config.sticky_prob if sticky_prob is None else sticky_prob
    if config.plain_ppo:
        if any(sil):
            raise ValueError("role must be 'explore' with plain_ppo (no SIL actors), got 'sil'")
        if fixed_goal is not None:
            raise ValueError(
                f"fixed_goal must be None with plain_ppo (its one goal is the end-of-episode "
                f"cell), got {fixed_goal}"
            )
        return [
            ExecutedAction(),
            StochasticActions(sticky, seed=list(seeds)),
            RewardSum(in_keys=["reward"], out_keys=["episode_score"]),
            FixedGoal(cells),
            *task.goal_obs_transforms(config),
        ]
    goals = GoalRewardTransform(
        cells,
        window=config.window,
        sub_goal_reward=config.sub_goal_reward,
        final_reward=config.final_reward,
        return_patience=config.return_patience,
        explore_patience=config.explore_patience,
        known_cells=archive,
    )
    selector = GoalSelector(
        goals,
        archive,
        follow_trajectory=config.follow_trajectory,
        fixed_goal=fixed_goal,
        draw=[draw_sil_goal if s else None for s in sil],
        seed=[stream_seed(seed, "choices") for seed in seeds],
        terminal_goal=task.goal_terminal_cell(config),
    )
    return [
        ExecutedAction(),
        StochasticActions([0.0 if s else sticky for s in sil], seed=list(seeds)),
        RewardSum(in_keys=["reward"], out_keys=["episode_score"]),
        selector,
        goals,
        ExplorationMode(
            goals,
            cells.neighbours,
            archive,
            random_prob=[0.0 if s else config.random_explore_prob for s in sil],
            hold_mean=config.hold_mean,
            horizon=config.explore_horizon,
            seed=[stream_seed(seed, "noops") for seed in seeds],
        ),
        *task.goal_obs_transforms(config),
        TrajectoryReplay(selector, goals, archive, gamma=config.ppo.gamma, active=sil),
    ]


def make_one_goal_env(
    config: PolicyExploreConfig,
    archive: PolicyArchive,
    *,
    seed: int = 0,
    fixed_goal: int | None = None,
    sticky_prob: float | None = None,
    role: str = "explore",
) -> TransformedEnv:
    """One goal env (batch size ``[]``): the task's env in a ``GymWrapper`` with the goal
    transforms, without the transforms over an episode's steps (the frame stack).

    Args:
        config: the run's settings.
        archive: the archive goals are drawn from and known cells read from.
        seed: seed of the env's draws (sticky actions, goals, exploration).
        fixed_goal: always return to this cell (the test of a trained policy; ``None``
            with ``config.plain_ppo``, whose one goal is fixed already).
        sticky_prob: overrides ``config.sticky_prob``.
        role: one of :data:`ROLES`; a SIL actor needs an archive with an ``action_key``.

    Raises:
        ValueError: an unknown ``role``.

    Examples:
        >>> from torchrl.envs.utils import check_env_specs
        >>> env = make_one_goal_env(PolicyExploreConfig(), PolicyArchive())
        >>> check_env_specs(env, seed=0)
        >>> env.reset()["goal"].shape
        torch.Size([81])
    """
    transforms = _goal_transforms(config, archive, [role], [seed], fixed_goal, sticky_prob)
    env = TransformedEnv(
        GymWrapper(run_task(config).goal_env(config)(), categorical_action_encoding=True),
        Compose(*transforms),
    )
    env.set_seed(seed)
    return env


def _goal_env_batch(
    config: PolicyExploreConfig,
    archive: PolicyArchive,
    primers: list[Transform],
    roles: list[str],
    seeds: list[int],
    fixed_goal: int | None = None,
    sticky_prob: float | None = None,
) -> TransformedEnv:
    """The goal envs of ``roles`` / ``seeds`` in one batched env with the shared transforms."""
    transforms = _goal_transforms(config, archive, roles, seeds, fixed_goal, sticky_prob)
    task = run_task(config)
    shared = [*task.goal_stack_transforms(config), InitTracker()]
    base = BatchedGymEnv(task.goal_env(config), len(roles), seed=seeds)
    return TransformedEnv(base, Compose(*transforms, *shared, *primers))


def _roles_and_seeds(
    config: PolicyExploreConfig, num_envs: int, num_sil_envs: int, seed: int | None
) -> tuple[list[str], list[int]]:
    roles = ["explore"] * num_envs + ["sil"] * num_sil_envs
    if seed is None:
        return roles, [worker_seed(config.seed, i) for i in range(len(roles))]
    return roles, [seed + i for i in range(len(roles))]


def make_goal_env(
    config: PolicyExploreConfig,
    archive: PolicyArchive,
    primers: list[Transform],
    *,
    num_envs: int | None = None,
    num_sil_envs: int = 0,
    seed: int | None = None,
    fixed_goal: int | None = None,
    sticky_prob: float | None = None,
) -> TransformedEnv:
    """The batch of ``num_envs`` (default ``config.num_envs``) exploring goal envs, then
    ``num_sil_envs`` SIL actors, in one batched env with the task's transforms over an
    episode's steps (the frame stack), ``is_init`` and ``primers`` (the network's recurrent
    state: ``gru.make_tensordict_primer()``)."""
    n = config.num_envs if num_envs is None else num_envs
    roles, seeds = _roles_and_seeds(config, n, num_sil_envs, seed)
    return _goal_env_batch(config, archive, primers, roles, seeds, fixed_goal, sticky_prob)


def goal_env_factories(
    config: PolicyExploreConfig,
    archive: PolicyArchive,
    primers: list[Transform],
    workers: int,
    num_sil_envs: int = 0,
) -> tuple[list[functools.partial[TransformedEnv]], list[int], torch.Tensor]:
    """The envs of :func:`make_goal_env` split over ``workers`` collector workers.

    Each worker gets a share of the exploring envs and of the SIL actors, with the seeds
    they have in the one-process batch, and reads its own copy of ``archive`` (give the
    collector ``shared={"archive": archive}`` so that the copies load the driver's archive
    before every batch). Returns the picklable factories, each one's number of envs, and
    the order that brings the rows of the workers' batches, concatenated, back to the
    one-process order (exploring envs, then SIL actors).

    Examples:
        >>> config = PolicyExploreConfig(num_envs=3)
        >>> fns, sizes, order = goal_env_factories(
        ...     config, PolicyArchive(), [], workers=2, num_sil_envs=1)
        >>> sizes, order.tolist()
        ([3, 1], [0, 3, 1, 2])
    """
    roles, seeds = _roles_and_seeds(config, config.num_envs, num_sil_envs, None)
    if not 1 <= workers <= len(roles):
        raise ValueError(f"workers must be in 1..{len(roles)} (the envs), got {workers}")
    explore = [i for i, r in enumerate(roles) if r == "explore"]
    sil = [i for i, r in enumerate(roles) if r == "sil"]
    shares = [s for s in (explore[w::workers] + sil[w::workers] for w in range(workers)) if s]
    fns = [
        functools.partial(
            _goal_env_batch,
            config,
            archive,
            primers,
            [roles[i] for i in share],
            [seeds[i] for i in share],
        )
        for share in shares
    ]
    placed = torch.tensor([i for share in shares for i in share])
    return fns, [len(share) for share in shares], torch.argsort(placed)
