"""What robustification needs to know about a task: envs, observation pipeline, networks.

A :class:`RobustifyTask` is a small picklable description (Atari game, Fetch task or the
toy corridor) that builds

* the deterministic gymnasium env the demonstrations were replayed in (training) and the
  stochastic one of the evaluation (Atari: ALE's sticky actions 0.25 and up to 30 no-ops;
  Fetch and the corridor: :class:`~torchrl_goexplore.robustify.transforms.StochasticActions`);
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
import numpy as np
import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.envs import (
    CatFrames,
    CatTensors,
    ClipTransform,
    DoubleToFloat,
    ObservationNorm,
    Transform,
)

from torchrl_goexplore.envs.atari import AtariExploreEnvFactory, is_atari
from torchrl_goexplore.envs.robotics import FetchExploreEnvFactory, is_robotics
from torchrl_goexplore.envs.toy import CodeCorridorEnv

__all__ = ["TASK_KINDS", "DownsampleFrames", "RobustifyTask"]

TASK_KINDS = ("atari", "fetch", "corridor")


class DownsampleFrames(Transform):
    """``[..., 210, 160, 3]`` uint8 RGB frames to ``[..., 3, 105, 80]`` (every other pixel),
    or to one grey channel ``[..., 1, 105, 80]`` with ``grey=True``.

    Examples:
        >>> t = DownsampleFrames()
        >>> t._apply_transform(torch.zeros(2, 210, 160, 3, dtype=torch.uint8)).shape
        torch.Size([2, 3, 105, 80])
    """

    def __init__(self, in_key: str = "pixels", out_key: str = "pixels", grey: bool = False) -> None:
        super().__init__(in_keys=[in_key], out_keys=[out_key])
        self.grey = grey

    def _apply_transform(self, obs: torch.Tensor) -> torch.Tensor:
        half = obs[..., ::2, ::2, :]
        if not self.grey:
            return half.movedim(-1, -3).contiguous()
        if half.device.type == "cpu":
            # numpy's strided integer arithmetic is 3-5 times faster here than torch's
            # (its integer division above all), and this runs at every env step
            return torch.from_numpy(_grey_numpy(half.numpy())).unsqueeze(-3)
        return _grey_torch(half).unsqueeze(-3)

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Any) -> Any:
        spec = observation_spec[self.in_keys[0]]
        channels = 1 if self.grey else spec.shape[-1]
        shape = (*spec.shape[:-3], channels, spec.shape[-3] // 2, spec.shape[-2] // 2)
        from torchrl.data import Bounded

        observation_spec[self.out_keys[0]] = Bounded(
            0, 255, shape=shape, dtype=torch.uint8, device=spec.device
        )
        return observation_spec


def _grey_numpy(rgb: np.ndarray) -> np.ndarray:
    """``round((r + g + b) / 3)`` of ``[..., 3]`` uint8 pixels, in integers: ``s / 3`` is
    never half an integer, so ``(2 s + 3) // 6`` is the rounded float mean exactly."""
    total = rgb[..., 0].astype(np.uint16)
    total += rgb[..., 1]
    total += rgb[..., 2]
    total *= 2
    total += 3
    total //= 6
    return total.astype(np.uint8)


def _grey_torch(rgb: torch.Tensor) -> torch.Tensor:
    """:func:`_grey_numpy` in torch, for frames on another device."""
    total = rgb.sum(-1, dtype=torch.int16)
    return torch.div(2 * total + 3, 6, rounding_mode="floor").to(torch.uint8)


@dataclass
class RobustifyTask:
    """A picklable description of the task being robustified.

    Args:
        kind: ``"atari"``, ``"fetch"`` or ``"corridor"``.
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

    Examples:
        >>> task = RobustifyTask("corridor", "corridor", corridor={"length": 5})
        >>> task.defaults()["gamma"]
        0.99
        >>> actor, critic, primers = task.make_networks()
        >>> len(primers)
        0
    """

    kind: str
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

    def __post_init__(self) -> None:
        from torchrl_goexplore.modules.policies import CONV_DTYPES

        if self.kind not in TASK_KINDS:
            raise ValueError(f"kind must be one of {TASK_KINDS}, got {self.kind!r}")
        if self.conv_dtype not in CONV_DTYPES:
            raise ValueError(
                f"conv_dtype must be one of {tuple(CONV_DTYPES)}, got {self.conv_dtype!r}"
            )
        if self.kind == "atari" and not is_atari(self.env_id):
            raise ValueError(f"an atari task needs an ALE/... env_id, got {self.env_id!r}")
        if self.kind == "fetch" and not is_robotics(self.env_id):
            raise ValueError(f"a fetch task needs a Fetch env_id, got {self.env_id!r}")
        if not self.init_scale > 0:
            raise ValueError(f"init_scale must be > 0, got {self.init_scale}")
        if self.kind != "fetch" and self.init_scale != 1.0:
            raise ValueError(f"init_scale applies to fetch tasks only, got {self.kind!r}")
        self.init_scale = float(self.init_scale)
        self._check_observation_norm()

    def _check_observation_norm(self) -> None:
        if self.obs_loc is None and self.obs_scale is None:
            return
        if self.kind != "fetch":
            raise ValueError(f"obs_loc / obs_scale apply to fetch tasks only, got {self.kind!r}")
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
        """This Fetch task with its network inputs standardised by the mean and standard
        deviation (floored at ``min_std``) of the inputs over the demonstrations' states.

        Fetch observations mix positions of about 1 m with velocities and finger widths of
        about 0.01; standardising them lets the first layer see the small ones. The
        statistics are fixed (stored in the task, hence in checkpoints), so training and
        evaluation see the same inputs.
        """
        if self.kind != "fetch":
            raise ValueError(f"observation norm applies to fetch tasks only, got {self.kind!r}")
        if not demos:
            raise ValueError("with_observation_norm needs at least one demonstration")
        if not min_std > 0:
            raise ValueError(f"min_std must be > 0, got {min_std}")
        inputs = torch.cat(
            [torch.cat([d["observation"], d["desired_goal"]], -1).double() for d in demos]
        )
        std = inputs.std(0, correction=0).clamp(min=min_std)
        return replace(self, obs_loc=tuple(inputs.mean(0).tolist()), obs_scale=tuple(std.tolist()))

    @classmethod
    def from_exploration_config(cls, config: dict[str, Any], **overrides: Any) -> RobustifyTask:
        """The task of an exploration run (its ``collector.json`` ``config``)."""
        env_id = overrides.pop("env_id", None) or config["env"]
        if env_id == "corridor":
            kind = "corridor"
        elif is_robotics(env_id):
            kind = "fetch"
        elif is_atari(env_id):
            kind = "atari"
        else:
            raise ValueError(f"no robustification task for env {env_id!r}")
        kwargs = dict(
            kind=kind,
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
        """The gymnasium env: deterministic for training, ALE-sticky for Atari evaluation."""
        if self.kind == "atari":
            return AtariExploreEnvFactory(
                self.env_id,
                obs_type="rgb",
                end_on_life_loss=False,  # no game over on life loss during training
                repeat_action_probability=0.25 if evaluation else 0.0,
            )()
        if self.kind == "fetch":
            return FetchExploreEnvFactory(
                self.env_id, seed=self.seed, max_episode_steps=self.max_episode_steps
            )()
        return CodeCorridorEnv(**self.corridor)

    def obs_transforms(self) -> list[Transform]:
        """Raw observations to network inputs."""
        if self.kind == "atari":
            return [
                DownsampleFrames("pixels", "pixels", grey=self.grey),
                CatFrames(N=self.frame_stack, dim=-3, in_keys=["pixels"]),
            ]
        if self.kind == "fetch":
            transforms: list[Transform] = [
                DoubleToFloat(),
                CatTensors(["observation", "desired_goal"], "observation_vector", del_keys=False),
            ]
            if self.obs_loc is not None:
                key = ["observation_vector"]
                transforms += [
                    ObservationNorm(
                        loc=torch.tensor(self.obs_loc),
                        scale=torch.tensor(self.obs_scale),
                        in_keys=key,
                        standard_normal=True,
                    ),
                    ClipTransform(in_keys=key, low=-self.obs_clip, high=self.obs_clip),
                ]
            return transforms
        return []

    def defaults(self) -> dict[str, Any]:
        """The paper's per-domain settings (SI 13-15, DESIGN.md)."""
        if self.kind == "atari":
            return dict(
                gamma=0.999, lag_window=12, extra_coef=7.0, spread=40, sticky_prob=0.25,
                noise_std=0.0, noop_max=30, reward_c=10.0, success_score=None,
            )  # fmt: skip
        if self.kind == "fetch":
            return dict(
                gamma=0.99, lag_window=10, extra_coef=4.0, spread=40, sticky_prob=0.25,
                noise_std=0.05, noop_max=0, reward_c=None, success_score=1.0,
            )  # fmt: skip
        return dict(
            gamma=0.99, lag_window=10, extra_coef=3.0, spread=3, sticky_prob=0.25,
            noise_std=0.0, noop_max=0, reward_c=None, success_score=1.0,
        )  # fmt: skip

    # -- networks ------------------------------------------------------------------
    def make_networks(self) -> tuple[nn.Module, nn.Module, list[Transform]]:
        """``(actor, critic, primers)``: primers add the recurrent state to the env."""
        from torchrl_goexplore.modules.policies import (
            CONV_DTYPES,
            make_atari_actor_critic,
            make_fetch_actor_critic,
            make_mlp_actor_critic,
        )

        env = self.gym_env()
        try:
            if self.kind == "atari":
                actor, critic, gru = make_atari_actor_critic(
                    int(env.action_space.n),
                    channels=(1 if self.grey else 3) * self.frame_stack,
                    hidden=self.hidden or 800,
                    widths=tuple(self.widths),
                    conv_dtype=CONV_DTYPES[self.conv_dtype],
                )
                return actor, critic, [gru.make_tensordict_primer()]
            if self.kind == "fetch":
                space = env.observation_space
                obs_dim = space["observation"].shape[0] + space["desired_goal"].shape[0]
                actor, critic, grus = make_fetch_actor_critic(
                    obs_dim, int(env.action_space.shape[0]), init_scale=self.init_scale
                )
                return actor, critic, [g.make_tensordict_primer() for g in grus]
            actor, critic = make_mlp_actor_critic(
                env.observation_space.shape[0], int(env.action_space.n), self.hidden or 64
            )
            return actor, critic, []
        finally:
            env.close()
