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
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import GRUModule, ProbabilisticActor

from torchrl_goexplore.modules.policies import (
    CONV_DTYPES,
    AtariTorso,
    SharedTorsoCritic,
    recurrent_actor_critic,
)

__all__ = ["JointHead", "TemperedLogits", "make_goal_conditioned_actor_critic"]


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
        if temperature.shape != (*logits.shape[:-1], 1):
            raise ValueError(
                f"temperature must have shape {[*logits.shape[:-1], 1]}, "
                f"got {list(temperature.shape)}"
            )
        if not bool((temperature > 0).all()):
            raise ValueError(
                f"temperature must be > 0, got a minimum of {float(temperature.min())}"
            )
        return logits / temperature.to(logits.dtype)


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
