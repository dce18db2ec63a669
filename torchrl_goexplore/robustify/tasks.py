"""What robustification needs to know about a task: envs, observation pipeline, networks.

A :class:`RobustifyTask` is a small picklable description: the task's name in
:mod:`torchrl_goexplore.tasks` (whose :class:`~torchrl_goexplore.tasks.Task` builds the
envs, transforms and networks), the env id, and the network and input settings of the run.
From the task it builds

* the deterministic gymnasium env the demonstrations were replayed in (training) and the
  stochastic one of the evaluation (Atari: ALE's sticky actions 0.25 and up to 30 no-ops;
  Fetch and the corridor: :class:`~torchrl_goexplore.envs.actions.StochasticActions`);
* the TorchRL transforms from raw observations to network inputs (Atari: 4 stacked RGB
  105x80 frames; Fetch: observation and goal concatenated, optionally standardised with
  the demonstrations' statistics, :meth:`RobustifyTask.with_observation_norm`);
* the paper's networks, and the paper's per-domain defaults (discount, lag window, extra
  steps, start spread).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

import gymnasium as gym
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from torch import nn
from torchrl.envs import Transform

from torchrl_goexplore.learning.update import collection_policy
from torchrl_goexplore.modules.step_policy import StepPolicy
from torchrl_goexplore.tasks import Task, get_task

__all__ = ["NETWORKS", "RobustifyTask", "make_networks"]

#: Robustification networks: the task's network in the paper, or feed-forward MLPs.
NETWORKS = ("paper", "mlp")


@dataclass
class RobustifyTask:
    """A picklable description of the task being robustified.

    Args:
        task: the task's name (:func:`~torchrl_goexplore.tasks.task_names`: ``"montezuma"``,
            ``"pitfall"``, ``"downscaled"`` for any ALE game, ``"fetch"``, ``"corridor"``).
        env_id: gymnasium id (``ALE/MontezumaRevenge-v5``, ``FetchPickAndPlace-v4``) or
            ``"corridor"``.
        seed: reset seed of the exploration run (fixes Fetch's object and goal).
        max_episode_steps: Fetch time limit.
        corridor: keyword arguments of :class:`~torchrl_goexplore.envs.toy.CodeCorridorEnv`.
        hidden: width of the Atari network (800 in the paper) or of the corridor MLP.
        frame_stack: stacked Atari frames (4).
        widths: the Atari network's filter counts (the paper's ``(64, 128, 128)``).
        grey: grey instead of RGB Atari frames (a third of the first layer's work).
        conv_dtype: ``"float32"`` or ``"bfloat16"``: precision of the Atari convolutions
            (:class:`~torchrl_goexplore.modules.AtariTorso`).
        obs_loc, obs_scale: Fetch only: the network input becomes
            ``clip((x - obs_loc) / obs_scale, -obs_clip, obs_clip)``, one entry per input
            feature (``None``: raw inputs, as in the paper). See
            :meth:`with_observation_norm`.
        obs_clip: bound of the standardised inputs.
        init_scale: Fetch only: the policy's Gaussian scale (before the tanh) at the start
            of training (:func:`~torchrl_goexplore.modules.make_fetch_actor_critic`).
        network: one of :data:`NETWORKS`: ``"paper"``, the task's network in the paper;
            ``"mlp"`` (Fetch and the mazes), feed-forward MLPs of ``hidden`` units (64), the
            network of TorchRL's MuJoCo PPO
            (:func:`~torchrl_goexplore.tasks.fetch.goal_env_networks`).

    Examples:
        >>> task = RobustifyTask("corridor", "corridor", corridor={"length": 5})
        >>> task.defaults()["gamma"]
        0.99
        >>> actor, critic, primers = task.make_networks()
        >>> len(primers)
        0
    """

    task: str
    env_id: str
    seed: int = 0
    max_episode_steps: int = 300
    corridor: dict[str, Any] = field(default_factory=dict)
    hidden: int | None = None
    frame_stack: int = 4
    widths: tuple[int, int, int] = (64, 128, 128)
    grey: bool = False
    conv_dtype: str = "float32"
    obs_loc: tuple[float, ...] | None = None
    obs_scale: tuple[float, ...] | None = None
    obs_clip: float = 5.0
    init_scale: float = 1.0
    network: str = "paper"

    def __post_init__(self) -> None:
        from torchrl_goexplore.modules.policies import CONV_DTYPES

        spec = get_task(self.task)
        if "robustify" not in spec.systems:
            raise ValueError(f"task {self.task!r} does not support robustification")
        if self.conv_dtype not in CONV_DTYPES:
            raise ValueError(
                f"conv_dtype must be one of {tuple(CONV_DTYPES)}, got {self.conv_dtype!r}"
            )
        spec.check_env(self.env_id)
        if self.network not in NETWORKS:
            raise ValueError(f"network must be one of {NETWORKS}, got {self.network!r}")
        if not self.init_scale > 0:
            raise ValueError(f"init_scale must be > 0, got {self.init_scale}")
        self.init_scale = float(self.init_scale)
        self._check_observation_norm()
        spec.check_robustify_settings(self)

    @property
    def spec(self) -> Task:
        """The task's :class:`~torchrl_goexplore.tasks.Task` (its envs, networks, settings)."""
        return get_task(self.task)

    def _check_observation_norm(self) -> None:
        if self.obs_loc is None and self.obs_scale is None:
            return
        if self.obs_loc is None or self.obs_scale is None:
            raise ValueError("obs_loc and obs_scale must be given together")
        if len(self.obs_loc) != len(self.obs_scale):
            raise ValueError(
                f"obs_loc ({len(self.obs_loc)} entries) and obs_scale "
                f"({len(self.obs_scale)}) must have the same length"
            )
        if min(self.obs_scale) <= 0:
            raise ValueError(f"obs_scale entries must be > 0, got min {min(self.obs_scale)}")
        if not self.obs_clip > 0:
            raise ValueError(f"obs_clip must be > 0, got {self.obs_clip}")
        self.obs_loc = tuple(float(v) for v in self.obs_loc)
        self.obs_scale = tuple(float(v) for v in self.obs_scale)

    def with_observation_norm(
        self, demos: list[TensorDictBase], min_std: float = 1e-3
    ) -> RobustifyTask:
        """This task with its network inputs standardised by the mean and standard
        deviation (floored at ``min_std``) of the inputs over the demonstrations' states
        (the task's ``observation_norm_inputs``; Fetch has them).

        The statistics are fixed (stored in the task, hence in checkpoints), so training and
        evaluation see the same inputs.
        """
        inputs_of = getattr(self.spec, "observation_norm_inputs", None)
        if inputs_of is None:
            raise ValueError(
                f"task {self.task!r} has no observation statistics (fetch and maze have)"
            )
        if not demos:
            raise ValueError("with_observation_norm needs at least one demonstration")
        if not min_std > 0:
            raise ValueError(f"min_std must be > 0, got {min_std}")
        inputs = inputs_of(demos)
        std = inputs.std(0, correction=0).clamp(min=min_std)
        return replace(self, obs_loc=tuple(inputs.mean(0).tolist()), obs_scale=tuple(std.tolist()))

    @classmethod
    def from_exploration_config(cls, config: dict[str, Any], **overrides: Any) -> RobustifyTask:
        """The task of an exploration run (its ``collector.json`` ``config``): the run's
        task (its ``cells``), on ``env_id`` if given (another game of the same task)."""
        env_id = overrides.pop("env_id", None) or config["env"]
        task = config.get("cells")
        if task is None:
            raise ValueError(f"no robustification task for env {env_id!r}")
        kwargs = dict(
            task=task,
            env_id=env_id,
            seed=int(config.get("seed", 0)),
            max_episode_steps=int(config.get("max_episode_steps") or 300),
            corridor=dict(config.get("corridor", {})),
        )
        kwargs.update(overrides)
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    # -- envs ----------------------------------------------------------------------
    def gym_env(self, evaluation: bool = False) -> gym.Env:
        """The gymnasium env: deterministic for training, the task's stochastic evaluation
        env with ``evaluation`` (ALE's sticky actions on Atari)."""
        return self.spec.robustify_env(self, evaluation)

    def obs_transforms(self) -> list[Transform]:
        """Raw observations to network inputs."""
        return self.spec.obs_transforms(self)

    def defaults(self) -> dict[str, Any]:
        """The paper's per-domain settings (SI 13-15, DESIGN.md)."""
        return self.spec.robustify_defaults()

    # -- networks ------------------------------------------------------------------
    def make_networks(self) -> tuple[nn.Module, nn.Module, list[Transform]]:
        """``(actor, critic, primers)``: primers add the recurrent state to the env."""
        return self.spec.robustify_networks(self)


def make_networks(
    task: RobustifyTask,
) -> tuple[nn.Module, nn.Module, TensorDictSequential | StepPolicy]:
    """The task's actor and critic and the collection policy (:func:`collection_policy`).

    Examples:
        >>> actor, critic, policy = make_networks(RobustifyTask("corridor", "corridor"))
        >>> "state_value" in policy.out_keys
        True
    """
    actor, critic, _ = task.make_networks()
    return actor, critic, collection_policy(actor, critic)
