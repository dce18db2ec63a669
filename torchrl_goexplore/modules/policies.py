"""The robustification networks of the paper, as TorchRL recurrent actor-critics.

* Atari: 4 stacked RGB 105x80 frames (12 channels) -> conv 64@8/4, 128@4/2, 128@3/1 ->
  FC 800 + LayerNorm -> GRU 800 -> policy logits and value (a shared torso).
* Fetch: separate policy and value towers, each FC 256 -> FC 128 + LayerNorm -> GRU 128,
  with a tanh-Gaussian policy; or, without memory, the feed-forward tanh-Gaussian MLPs of
  TorchRL's MuJoCo PPO (:func:`make_mlp_gaussian_actor_critic`).

Both use TorchRL's :class:`~torchrl.modules.GRUModule`, so the hidden state travels in the
tensordict (``recurrent_state_*`` keys, added to an env by ``make_tensordict_primer()``), and
the demonstration warm-up steps of
:class:`~torchrl_goexplore.robustify.transforms.BackwardStartTransform` initialise it.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import (
    AddStateIndependentNormalScale,
    TensorDictModule,
    TensorDictModuleBase,
    TensorDictSequential,
)
from torch import nn
from torch.distributions import Categorical
from torchrl.modules import GRUModule, ProbabilisticActor, TanhNormal
from torchrl.modules.distributions import NormalParamExtractor

__all__ = [
    "CONV_DTYPES",
    "AtariTorso",
    "SharedTorsoCritic",
    "fast_bfloat16",
    "make_atari_actor_critic",
    "make_fetch_actor_critic",
    "make_mlp_actor_critic",
    "make_mlp_gaussian_actor_critic",
    "recurrent_actor_critic",
]


#: Names of the Atari convolutions' precisions (``--conv-dtype`` on the CLI).
CONV_DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16}


def fast_bfloat16(device: str | torch.device = "cpu") -> bool:
    """Whether ``device`` runs bfloat16 convolutions natively.

    A CPU does through oneDNN when it has AVX512-BF16 or AMX; on one with only AVX2 the
    bfloat16 convolutions are emulated and run several times slower than float32 (on an
    AVX2 EPYC a bfloat16 robustification of Montezuma's Revenge made 17 steps/s, the same
    run in float32 100). A CUDA device does when it supports bfloat16.

    Examples:
        >>> isinstance(fast_bfloat16("cpu"), bool)
        True
    """
    device = torch.device(device)
    if device.type == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    if device.type != "cpu" or not torch.backends.mkldnn.is_available():
        return False
    return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


class AtariTorso(nn.Module):
    """Conv 64@8/4, 128@4/2, 128@3/1 then FC ``hidden`` + LayerNorm, on ``[*, C, 105, 80]``.

    ``widths`` changes the three filter counts (the paper's are ``(64, 128, 128)``; narrower
    ones make CPU training affordable). The convolutions run in channels-last layout (the
    fast one for oneDNN on CPU); ``conv_dtype=torch.bfloat16`` runs them under autocast in
    bfloat16 (optimisation about 2.6x faster on a CPU with AMX), while the fully
    connected layers, the GRU and the heads stay in float32. With ``goal_size > 0`` a goal
    vector ``[*, goal_size]`` is concatenated to the flattened convolutions before the FC
    layer (the network of policy-based Go-Explore).

    Examples:
        >>> AtariTorso(channels=12)(torch.zeros(2, 12, 105, 80)).shape
        torch.Size([2, 800])
        >>> AtariTorso(4, 64, (8, 8, 8), torch.bfloat16)(torch.zeros(3, 4, 105, 80)).dtype
        torch.float32
        >>> torso = AtariTorso(3, 16, (4, 4, 4), goal_size=5)
        >>> torso(torch.zeros(2, 3, 105, 80), torch.ones(2, 5)).shape
        torch.Size([2, 16])
    """

    def __init__(
        self,
        channels: int = 12,
        hidden: int = 800,
        widths: tuple[int, int, int] = (64, 128, 128),
        conv_dtype: torch.dtype = torch.float32,
        goal_size: int = 0,
    ) -> None:
        super().__init__()
        if goal_size < 0:
            raise ValueError(f"goal_size must be >= 0, got {goal_size}")
        if len(widths) != 3 or min(widths) < 1:
            raise ValueError(f"widths must be three positive filter counts, got {widths}")
        if conv_dtype not in CONV_DTYPES.values():
            raise ValueError(
                f"conv_dtype must be one of {list(CONV_DTYPES.values())}, got {conv_dtype}"
            )
        self.conv_dtype, self.goal_size = conv_dtype, goal_size
        w1, w2, w3 = widths
        self.conv = nn.Sequential(
            nn.Conv2d(channels, w1, 8, stride=4),
            nn.ReLU(),
            nn.Conv2d(w1, w2, 4, stride=2),
            nn.ReLU(),
            nn.Conv2d(w2, w3, 3, stride=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        self.conv.to(memory_format=torch.channels_last)
        with torch.no_grad():
            flat = self.conv(torch.zeros(1, channels, 105, 80)).shape[-1]
        self.fc = nn.Sequential(
            nn.Linear(flat + goal_size, hidden), nn.LayerNorm(hidden), nn.ReLU()
        )

    def forward(self, pixels: torch.Tensor, goal: torch.Tensor | None = None) -> torch.Tensor:
        batch = pixels.shape[:-3]
        self._check_goal(batch, goal)
        # layout change on the uint8 frames (a quarter of the bytes of float ones)
        x = pixels.reshape(-1, *pixels.shape[-3:]).contiguous(memory_format=torch.channels_last)
        x = x.to(self.conv_dtype).mul_(1.0 / 255.0)
        if self.conv_dtype == torch.float32:
            conv = self.conv(x)
        else:
            with torch.autocast(x.device.type, dtype=self.conv_dtype):
                conv = self.conv(x)
        conv = conv.float()
        if goal is not None:
            conv = torch.cat([conv, goal.reshape(-1, self.goal_size).to(conv.dtype)], -1)
        return self.fc(conv).reshape(*batch, -1)

    def _check_goal(self, batch: torch.Size, goal: torch.Tensor | None) -> None:
        if self.goal_size == 0:
            if goal is not None:
                raise ValueError("goal given to an AtariTorso built with goal_size=0")
            return
        if goal is None:
            raise ValueError(f"this AtariTorso needs a goal of size {self.goal_size}, got None")
        if goal.shape != (*batch, self.goal_size):
            raise ValueError(
                f"goal must have shape {[*batch, self.goal_size]} (the pixels' batch, "
                f"goal_size), got {list(goal.shape)}"
            )


class SharedTorsoCritic(TensorDictModuleBase):
    """A value head on the actor's torso that reuses the features the actor just wrote.

    When ``features_key`` is already in the tensordict (the actor ran on it: in a PPO loss,
    or in the collection policy), only the head runs, so the torso and GRU are computed
    once; otherwise the whole ``body`` runs first. Remove stale features (e.g. those a
    collector stored) before giving a tensordict to it.

    Args:
        body: the shared modules (torso, GRU) writing ``features_key``.
        head: the value head reading ``features_key``.
        features_key: the entry shared by the actor and the critic.
    """

    def __init__(
        self, body: TensorDictSequential, head: TensorDictModule, features_key: str = "features"
    ) -> None:
        super().__init__()
        self.body, self.head, self.features_key = body, head, features_key
        self.in_keys = list(body.in_keys)
        self.out_keys = list(head.out_keys) + list(body.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.features_key not in tensordict.keys():
            tensordict = self.body(tensordict)
        return self.head(tensordict)


def make_atari_actor_critic(
    num_actions: int,
    channels: int = 12,
    hidden: int = 800,
    pixels_key: str = "pixels",
    widths: tuple[int, int, int] = (64, 128, 128),
    conv_dtype: torch.dtype = torch.float32,
) -> tuple[ProbabilisticActor, SharedTorsoCritic, GRUModule]:
    """The paper's Atari actor and critic sharing one torso and GRU.

    Args:
        num_actions: size of the discrete action space.
        channels: input channels (3 RGB or 1 grey, times the stacked frames).
        hidden: width of the FC layer and the GRU (800 in the paper).
        pixels_key: the observation entry.
        widths: the three conv filter counts.
        conv_dtype: precision of the convolutions (see :class:`AtariTorso`).

    Returns:
        ``(actor, critic, gru)``; ``gru.make_tensordict_primer()`` adds its hidden state to
        an env, ``gru.set_recurrent_mode(True)`` runs it over ``[B, T]`` sequences.

    Examples:
        >>> from tensordict import TensorDict
        >>> actor, critic, gru = make_atari_actor_critic(18, hidden=64)
        >>> td = TensorDict({"pixels": torch.zeros(2, 12, 105, 80, dtype=torch.uint8),
        ...                  "is_init": torch.ones(2, 1, dtype=torch.bool)}, [2])
        >>> td = actor(td)
        >>> td["action"].shape, critic(td)["state_value"].shape
        (torch.Size([2]), torch.Size([2, 1]))
    """
    if num_actions < 1:
        raise ValueError(f"num_actions must be >= 1, got {num_actions}")
    torso = TensorDictModule(
        AtariTorso(channels, hidden, widths, conv_dtype), [pixels_key], ["embed"]
    )
    gru = GRUModule(input_size=hidden, hidden_size=hidden, in_key="embed", out_key="features")
    policy_head = TensorDictModule(nn.Linear(hidden, num_actions), ["features"], ["logits"])
    value_head = TensorDictModule(nn.Linear(hidden, 1), ["features"], ["state_value"])
    return recurrent_actor_critic(torso, gru, policy_head, value_head)


def recurrent_actor_critic(
    torso: TensorDictModule,
    gru: GRUModule,
    policy_head: TensorDictModule,
    value_head: TensorDictModule,
    distribution_class: type = Categorical,
    distribution_kwargs: dict | None = None,
) -> tuple[ProbabilisticActor, SharedTorsoCritic, GRUModule]:
    """``(actor, critic, gru)`` of a recurrent policy: the actor samples from
    ``distribution_class`` (a categorical by default) of ``policy_head``'s outputs (named
    as the distribution's arguments: ``"logits"``, or ``"loc"`` and ``"scale"``), with its
    log-probability, and the critic's ``value_head`` shares the torso and the GRU."""
    actor = ProbabilisticActor(
        TensorDictSequential(torso, gru, policy_head),
        in_keys=list(policy_head.out_keys),
        distribution_class=distribution_class,
        distribution_kwargs=distribution_kwargs,
        return_log_prob=True,
    )
    critic = SharedTorsoCritic(TensorDictSequential(torso, gru), value_head)
    return actor, critic, gru


def _tower(obs_dim: int, out_key: str, prefix: str) -> tuple[TensorDictModule, GRUModule]:
    mlp = nn.Sequential(
        nn.Linear(obs_dim, 256), nn.ReLU(), nn.Linear(256, 128), nn.LayerNorm(128), nn.ReLU()
    )
    module = TensorDictModule(mlp, ["observation_vector"], [f"{prefix}_embed"])
    gru = GRUModule(
        input_size=128,
        hidden_size=128,
        in_keys=[f"{prefix}_embed", f"{prefix}_h"],
        out_keys=[out_key, ("next", f"{prefix}_h")],
    )
    return module, gru


def make_fetch_actor_critic(
    obs_dim: int, action_dim: int = 4, init_scale: float = 1.0
) -> tuple[ProbabilisticActor, TensorDictSequential, list[GRUModule]]:
    """Fetch actor and critic: separate FC 256 -> FC 128 + LayerNorm -> GRU 128 towers.

    The observation is read from ``"observation_vector"`` (concatenate observation and
    goal with TorchRL's ``CatTensors``). The actor is a ``TanhNormal`` whose scale (before
    the tanh) is a biased softplus of the head's output, ``init_scale`` where the output
    is zero: the policy's spread at the start of training. Returns
    ``(actor, critic, [actor_gru, critic_gru])``.

    Examples:
        >>> from tensordict import TensorDict
        >>> actor, critic, grus = make_fetch_actor_critic(28)
        >>> td = TensorDict({"observation_vector": torch.zeros(3, 28),
        ...                  "is_init": torch.ones(3, 1, dtype=torch.bool)}, [3])
        >>> td = actor(td)
        >>> td["action"].shape, bool(td["action"].abs().max() <= 1)
        (torch.Size([3, 4]), True)
    """
    if obs_dim < 1 or action_dim < 1:
        raise ValueError(f"obs_dim and action_dim must be >= 1, got {obs_dim}, {action_dim}")
    if not init_scale > 0:
        raise ValueError(f"init_scale must be > 0, got {init_scale}")
    p_tower, p_gru = _tower(obs_dim, "policy_features", "policy")
    v_tower, v_gru = _tower(obs_dim, "value_features", "value")
    head = TensorDictModule(
        nn.Sequential(
            nn.Linear(128, 2 * action_dim),
            NormalParamExtractor(scale_mapping=f"biased_softplus_{float(init_scale)}"),
        ),
        ["policy_features"],
        ["loc", "scale"],
    )
    actor = ProbabilisticActor(
        TensorDictSequential(p_tower, p_gru, head),
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        return_log_prob=True,
    )
    value_head = TensorDictModule(nn.Linear(128, 1), ["value_features"], ["state_value"])
    critic = TensorDictSequential(v_tower, v_gru, value_head)
    return actor, critic, [p_gru, v_gru]


def make_mlp_actor_critic(
    obs_dim: int, num_actions: int, hidden: int = 64, obs_key: str = "observation"
) -> tuple[ProbabilisticActor, TensorDictModule]:
    """A small feed-forward actor and critic (separate towers) for discrete toy tasks.

    Examples:
        >>> from tensordict import TensorDict
        >>> actor, critic = make_mlp_actor_critic(5, 3)
        >>> td = critic(actor(TensorDict({"observation": torch.zeros(2, 5)}, [2])))
        >>> td["action"].shape, td["state_value"].shape
        (torch.Size([2]), torch.Size([2, 1]))
    """
    if obs_dim < 1 or num_actions < 1 or hidden < 1:
        raise ValueError(
            f"obs_dim, num_actions and hidden must be >= 1, got {obs_dim}, {num_actions}, {hidden}"
        )

    def mlp(out: int) -> nn.Sequential:
        return nn.Sequential(
            nn.Linear(obs_dim, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(),
            nn.Linear(hidden, out),
        )  # fmt: skip

    actor = ProbabilisticActor(
        TensorDictModule(mlp(num_actions), [obs_key], ["logits"]),
        in_keys=["logits"],
        distribution_class=Categorical,
        return_log_prob=True,
    )
    critic = TensorDictModule(mlp(1), [obs_key], ["state_value"])
    return actor, critic


def make_mlp_gaussian_actor_critic(
    obs_dim: int,
    action_dim: int,
    hidden: int = 64,
    init_scale: float = 1.0,
    obs_key: str = "observation_vector",
) -> tuple[ProbabilisticActor, TensorDictModule]:
    """A feed-forward tanh-Gaussian actor and critic, the network of TorchRL's MuJoCo PPO:
    separate MLPs of two ``tanh`` layers of ``hidden`` units; the Gaussian's scale (before
    the tanh) is one learned parameter per action entry, independent of the state,
    ``init_scale`` at the start (a biased softplus of zero).

    Orthogonal weights and zero biases, the policy mean's layer scaled by 0.01 (actions
    start near the middle of their range) and the hidden layers by sqrt(2), as PPO
    implementations commonly start.

    Examples:
        >>> from tensordict import TensorDict
        >>> actor, critic = make_mlp_gaussian_actor_critic(28, 4)
        >>> td = critic(actor(TensorDict({"observation_vector": torch.zeros(3, 28)}, [3])))
        >>> td["action"].shape, td["state_value"].shape, bool(td["action"].abs().max() <= 1)
        (torch.Size([3, 4]), torch.Size([3, 1]), True)
        >>> round(float(td["scale"][0, 0]), 4)
        1.0
    """
    if obs_dim < 1 or action_dim < 1 or hidden < 1:
        raise ValueError(
            f"obs_dim, action_dim and hidden must be >= 1, got {obs_dim}, {action_dim}, {hidden}"
        )
    if not init_scale > 0:
        raise ValueError(f"init_scale must be > 0, got {init_scale}")

    def mlp(out: int, last_gain: float) -> nn.Sequential:
        layers = [nn.Linear(obs_dim, hidden), nn.Linear(hidden, hidden), nn.Linear(hidden, out)]
        for layer, gain in zip(layers, (2**0.5, 2**0.5, last_gain)):
            nn.init.orthogonal_(layer.weight, gain)
            nn.init.zeros_(layer.bias)
        return nn.Sequential(layers[0], nn.Tanh(), layers[1], nn.Tanh(), layers[2])

    mapping = f"biased_softplus_{float(init_scale)}"
    policy = nn.Sequential(
        mlp(action_dim, 0.01), AddStateIndependentNormalScale(action_dim, scale_mapping=mapping)
    )
    actor = ProbabilisticActor(
        TensorDictModule(policy, [obs_key], ["loc", "scale"]),
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        return_log_prob=True,
    )
    critic = TensorDictModule(mlp(1, 1.0), [obs_key], ["state_value"])
    return actor, critic
