"""The goal-conditioned network of policy-based Go-Explore (Supplementary Algorithm 3).

4 stacked colour frames 105x80 -> conv 64@8/4, 128@4/2, 128@3/1 -> flatten, concatenate the
goal -> FC 800 + LayerNorm -> GRU 800 -> the policy and value heads, which both read
``[GRU output, FC output]``. The policy's logits are divided by the entropy temperature of
UPDATEENTROPY, which
:class:`~torchrl_goexplore.policy_explore.goals.transforms.GoalRewardTransform` writes beside
each state (``entropy_temperature``, with the goal's one-hot ``goal``), so a temperature
above 1 makes the policy explore more.

The convolutions and FC layer are the robustification network's
:class:`~torchrl_goexplore.modules.policies.AtariTorso` (with ``goal_size``); the GRU is
TorchRL's :class:`~torchrl.modules.GRUModule`, whose hidden state travels in the tensordict
and is reset where ``is_init`` is set (add :class:`~torchrl.envs.InitTracker` and
``gru.make_tensordict_primer()`` to the env).

For continuous actions and vector observations (the robot mazes),
:func:`make_goal_conditioned_gaussian_actor_critic` has the same shape with an MLP in place
of the convolutions and a tanh-Gaussian policy whose scale the temperature multiplies
(:class:`TemperedNormalParams`).
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import GRUModule, ProbabilisticActor, TanhNormal
from torchrl.modules.distributions import NormalParamExtractor

from torchrl_goexplore.modules.policies import (
    CONV_DTYPES,
    AtariTorso,
    SharedTorsoCritic,
    recurrent_actor_critic,
)

__all__ = [
    "GoalVectorTorso",
    "JointHead",
    "TemperedLogits",
    "TemperedNormalParams",
    "make_goal_conditioned_actor_critic",
    "make_goal_conditioned_gaussian_actor_critic",
]


class JointHead(nn.Module):
    """A linear layer on the concatenation ``[features, embed]`` (GRU output, FC output).

    Examples:
        >>> JointHead(4, 1)(torch.zeros(3, 4), torch.zeros(3, 4)).shape
        torch.Size([3, 1])
    """

    def __init__(self, hidden: int, out_features: int) -> None:
        super().__init__()
        if hidden < 1 or out_features < 1:
            raise ValueError(f"hidden and out_features must be >= 1, got {hidden}, {out_features}")
        self.linear = nn.Linear(2 * hidden, out_features)

    def forward(self, features: torch.Tensor, embed: torch.Tensor) -> torch.Tensor:
        return self.linear(torch.cat([features, embed], -1))


class TemperedLogits(JointHead):
    """Policy logits from ``[features, embed]``, divided by a temperature ``[*, 1]``.

    The temperature must be positive (UPDATEENTROPY's ``e >= 1``).

    Examples:
        >>> head = TemperedLogits(4, 3)
        >>> f, e = torch.ones(2, 4), torch.ones(2, 4)
        >>> one = head(f, e, torch.ones(2, 1))
        >>> torch.allclose(head(f, e, torch.full((2, 1), 2.0)), one / 2)
        True
    """

    def forward(  # type: ignore[override]
        self, features: torch.Tensor, embed: torch.Tensor, temperature: torch.Tensor
    ) -> torch.Tensor:
        logits = super().forward(features, embed)
        _check_temperature(temperature, logits.shape[:-1])
        return logits / temperature.to(logits.dtype)


def _check_temperature(temperature: torch.Tensor, batch: torch.Size) -> None:
    if temperature.shape != (*batch, 1):
        raise ValueError(
            f"temperature must have shape {[*batch, 1]}, got {list(temperature.shape)}"
        )
    if not bool((temperature > 0).all()):
        raise ValueError(f"temperature must be > 0, got a minimum of {float(temperature.min())}")


class TemperedNormalParams(JointHead):
    """Gaussian ``(loc, scale)`` from ``[features, embed]``, the scale multiplied by a
    temperature ``[*, 1]``.

    The scale is a biased softplus of the head's output (``init_scale`` where the output
    is zero: the policy's spread at the start of training), as in the robustification
    networks. Multiplying it by the temperature ``T`` is the Gaussian counterpart of
    dividing categorical logits by ``T``: the differential entropy of a Gaussian grows by
    exactly ``log T`` per action dimension (``0.5 * log(2 pi e sigma^2)``), as dividing
    logits flattens a categorical toward the uniform. Under a tanh squash (``TanhNormal``)
    the entropy of the bounded action grows by less where the Gaussian's mass saturates.

    Examples:
        >>> head = TemperedNormalParams(4, 2)
        >>> f, e = torch.ones(3, 4), torch.ones(3, 4)
        >>> loc, scale = head(f, e, torch.ones(3, 1))
        >>> loc2, scale2 = head(f, e, torch.full((3, 1), 2.5))
        >>> loc.shape, torch.equal(loc, loc2), torch.allclose(scale2, 2.5 * scale)
        (torch.Size([3, 2]), True, True)
    """

    def __init__(self, hidden: int, action_dim: int, init_scale: float = 1.0) -> None:
        super().__init__(hidden, 2 * action_dim)
        if not init_scale > 0:
            raise ValueError(f"init_scale must be > 0, got {init_scale}")
        self.extract = NormalParamExtractor(scale_mapping=f"biased_softplus_{float(init_scale)}")

    def forward(  # type: ignore[override]
        self, features: torch.Tensor, embed: torch.Tensor, temperature: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        loc, scale = self.extract(super().forward(features, embed))
        _check_temperature(temperature, loc.shape[:-1])
        return loc, scale * temperature.to(scale.dtype)


class GoalVectorTorso(nn.Module):
    """FC ``hidden`` + ReLU, then FC ``hidden`` + LayerNorm + ReLU on ``[observation, goal]``.

    The first layer stands where the Atari torso has its convolutions, the second is its
    FC + LayerNorm, whose output the GRU reads and the heads read beside the GRU's.

    Examples:
        >>> GoalVectorTorso(8, 12, hidden=16)(torch.zeros(2, 5, 8), torch.zeros(2, 5, 12)).shape
        torch.Size([2, 5, 16])
    """

    def __init__(self, obs_dim: int, goal_size: int, hidden: int = 256) -> None:
        super().__init__()
        for name, value in (("obs_dim", obs_dim), ("goal_size", goal_size), ("hidden", hidden)):
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        self.obs_dim, self.goal_size = obs_dim, goal_size
        self.mlp = nn.Sequential(
            nn.Linear(obs_dim + goal_size, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.LayerNorm(hidden),
            nn.ReLU(),
        )

    def forward(self, observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        if observation.shape[-1] != self.obs_dim or goal.shape != (
            *observation.shape[:-1],
            self.goal_size,
        ):
            raise ValueError(
                f"observation [*, {self.obs_dim}] and goal [*, {self.goal_size}] with the same "
                f"batch expected, got {list(observation.shape)} and {list(goal.shape)}"
            )
        return self.mlp(torch.cat([observation, goal.to(observation.dtype)], -1))


def make_goal_conditioned_actor_critic(
    num_actions: int,
    goal_size: int,
    widths: tuple[int, int, int] = (64, 128, 128),
    hidden: int = 800,
    frames: int = 4,
    grey: bool = False,
    conv_dtype: torch.dtype = torch.float32,
    pixels_key: str = "pixels",
    goal_key: str = "goal",
    temperature_key: str = "entropy_temperature",
    recurrent_state_key: str = "recurrent_state",
) -> tuple[ProbabilisticActor, SharedTorsoCritic, GRUModule]:
    """The published runs' goal-conditioned actor and critic, sharing torso and GRU.

    Args:
        num_actions: size of the discrete action space.
        goal_size: length of the goal vector (the concatenated one-hot cell attributes,
            e.g. about 51 on Montezuma's Revenge).
        widths: the three conv filter counts (the paper's are ``(64, 128, 128)``).
        hidden: width of the FC layer and the GRU (800 in the paper).
        frames: stacked frames in ``pixels_key``.
        grey: the frames have 1 channel instead of 3 (RGB).
        conv_dtype: precision of the convolutions (one of
            :data:`~torchrl_goexplore.modules.policies.CONV_DTYPES`'s values).
        pixels_key: the ``uint8`` frames ``[*, frames * (1 or 3), 105, 80]``.
        goal_key: the goal vector ``[*, goal_size]``.
        temperature_key: the entropy temperature ``[*, 1]`` dividing the logits.
        recurrent_state_key: the GRU's hidden state entry (read at the root, written in
            ``"next"``).

    Returns:
        ``(actor, critic, gru)``: a :class:`~torchrl.modules.ProbabilisticActor` with a
        categorical distribution on the tempered ``"logits"`` (writing ``"action"`` and
        its log-probability), a :class:`~torchrl_goexplore.modules.policies.SharedTorsoCritic`
        writing ``"state_value"``, and the GRU: ``gru.make_tensordict_primer()`` adds its
        hidden state to an env, and under ``torchrl.modules.set_recurrent_mode(True)`` the
        modules run over ``[B, T]`` sequences.

    Raises:
        ValueError: a size below 1, or a ``conv_dtype`` not in ``CONV_DTYPES``.

    Examples:
        >>> from tensordict import TensorDict
        >>> actor, critic, gru = make_goal_conditioned_actor_critic(
        ...     5, goal_size=7, widths=(4, 4, 4), hidden=8, frames=2)
        >>> td = TensorDict({"pixels": torch.zeros(3, 6, 105, 80, dtype=torch.uint8),
        ...                  "goal": torch.zeros(3, 7),
        ...                  "entropy_temperature": torch.ones(3, 1),
        ...                  "is_init": torch.ones(3, 1, dtype=torch.bool)}, [3])
        >>> td = critic(actor(td))
        >>> td["action"].shape, td["logits"].shape, td["state_value"].shape
        (torch.Size([3]), torch.Size([3, 5]), torch.Size([3, 1]))
        >>> td["next", "recurrent_state"].shape
        torch.Size([3, 1, 8])
    """
    sizes = {"num_actions": num_actions, "goal_size": goal_size, "hidden": hidden, "frames": frames}
    for name, value in sizes.items():
        if value < 1:
            raise ValueError(f"{name} must be >= 1, got {value}")
    if conv_dtype not in CONV_DTYPES.values():
        raise ValueError(
            f"conv_dtype must be one of {list(CONV_DTYPES.values())}, got {conv_dtype}"
        )
    channels = frames * (1 if grey else 3)
    torso = TensorDictModule(
        AtariTorso(channels, hidden, tuple(widths), conv_dtype, goal_size=goal_size),
        [pixels_key, goal_key],
        ["embed"],
    )
    gru = GRUModule(
        input_size=hidden,
        hidden_size=hidden,
        in_keys=["embed", recurrent_state_key],
        out_keys=["features", ("next", recurrent_state_key)],
    )
    policy_head = TensorDictModule(
        TemperedLogits(hidden, num_actions), ["features", "embed", temperature_key], ["logits"]
    )
    value_head = TensorDictModule(JointHead(hidden, 1), ["features", "embed"], ["state_value"])
    return recurrent_actor_critic(torso, gru, policy_head, value_head)


def make_goal_conditioned_gaussian_actor_critic(
    obs_dim: int,
    action_dim: int,
    goal_size: int,
    hidden: int = 256,
    *,
    low: float = -1.0,
    high: float = 1.0,
    init_scale: float = 1.0,
    obs_key: str = "observation_vector",
    goal_key: str = "goal",
    temperature_key: str = "entropy_temperature",
    recurrent_state_key: str = "recurrent_state",
) -> tuple[ProbabilisticActor, SharedTorsoCritic, GRUModule]:
    """The goal-conditioned actor and critic for vector observations and continuous
    actions, sharing torso and GRU: the Atari network's shape with an MLP torso.

    ``[observation, goal]`` -> :class:`GoalVectorTorso` (FC ``hidden``, FC ``hidden`` +
    LayerNorm) -> GRU ``hidden`` -> policy and value heads on ``[GRU output, FC output]``.
    The policy is a :class:`~torchrl.modules.TanhNormal` on ``[low, high]`` whose scale is
    multiplied by the entropy temperature (:class:`TemperedNormalParams`). A tanh-Gaussian
    rather than a clipped Gaussian: every sample lies in the bounds, so the action the env
    executes, the archive stores and the SIL actors replay is the very action whose
    log-probability PPO weighs (a clipped sample would be another point than the one the
    Gaussian scored), as in the robustification networks; its log-probability stays finite
    at the bounds themselves (random exploration's uniform actions may lie there).

    Args:
        obs_dim: length of the observation vector (the concatenated observation entries).
        action_dim: length of an action.
        goal_size: length of the goal vector (the one-hot cell encoding).
        hidden: width of the FC layers and the GRU.
        low, high: the action bounds (one value for every dimension).
        init_scale: the Gaussian's scale at a zero head output (temperature 1).
        obs_key: the observation vector ``[*, obs_dim]`` (``float32``).
        goal_key: the goal vector ``[*, goal_size]``.
        temperature_key: the entropy temperature ``[*, 1]`` multiplying the scale.
        recurrent_state_key: the GRU's hidden state entry (read at the root, written in
            ``"next"``).

    Returns:
        ``(actor, critic, gru)`` as :func:`make_goal_conditioned_actor_critic`'s, the actor
        writing ``"loc"``, ``"scale"``, ``"action"`` and its log-probability.

    Raises:
        ValueError: a size below 1, ``low >= high`` or ``init_scale <= 0``.

    Examples:
        >>> from tensordict import TensorDict
        >>> actor, critic, gru = make_goal_conditioned_gaussian_actor_critic(8, 2, 12, hidden=16)
        >>> td = TensorDict({"observation_vector": torch.zeros(3, 8), "goal": torch.zeros(3, 12),
        ...                  "entropy_temperature": torch.ones(3, 1),
        ...                  "is_init": torch.ones(3, 1, dtype=torch.bool)}, [3])
        >>> td = critic(actor(td))
        >>> td["action"].shape, bool(td["action"].abs().max() <= 1), td["state_value"].shape
        (torch.Size([3, 2]), True, torch.Size([3, 1]))
        >>> td["next", "recurrent_state"].shape
        torch.Size([3, 1, 16])
    """
    if action_dim < 1:
        raise ValueError(f"action_dim must be >= 1, got {action_dim}")
    if not low < high:
        raise ValueError(f"low must be < high (the action bounds), got {low}, {high}")
    torso = TensorDictModule(
        GoalVectorTorso(obs_dim, goal_size, hidden), [obs_key, goal_key], ["embed"]
    )
    gru = GRUModule(
        input_size=hidden,
        hidden_size=hidden,
        in_keys=["embed", recurrent_state_key],
        out_keys=["features", ("next", recurrent_state_key)],
    )
    policy_head = TensorDictModule(
        TemperedNormalParams(hidden, action_dim, init_scale),
        ["features", "embed", temperature_key],
        ["loc", "scale"],
    )
    value_head = TensorDictModule(JointHead(hidden, 1), ["features", "embed"], ["state_value"])
    return recurrent_actor_critic(
        torso,
        gru,
        policy_head,
        value_head,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": float(low), "high": float(high)},
    )
