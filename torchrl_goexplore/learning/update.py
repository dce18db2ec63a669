"""The learning side of robustification: networks, the PPO + SIL loss, GAE, the update.

TorchRL's :class:`~torchrl.objectives.value.GAE` (the loss's value estimator) computes the
advantages from the values the collector recorded (:func:`next_state_values`);
:func:`ppo_sil_update` optimises :class:`~torchrl_goexplore.objectives.PPOSILLoss` (PPO on
the training rows, SIL on the SIL actors' rows) with the recurrent modules in recurrent
mode.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn
from torchrl.modules import set_recurrent_mode
from torchrl.objectives import ValueEstimators

from torchrl_goexplore.learning.config import PPOConfig
from torchrl_goexplore.modules.step_policy import StepPolicy
from torchrl_goexplore.objectives.ppo_sil import PPOSILLoss

__all__ = [
    "collection_policy",
    "compute_advantages",
    "join_row_groups",
    "load_learner_state",
    "make_loss",
    "next_batch",
    "next_state_values",
    "ppo_sil_update",
    "stale_actor_keys",
]


def load_learner_state(
    state: dict, actor: nn.Module, critic: nn.Module, optimizer: torch.optim.Optimizer, lr: float
) -> None:
    """Loads a checkpoint's ``"actor"``, ``"critic"`` and ``"optimizer"`` entries.

    The loss shares the actor's and critic's parameters, so it needs no entry of its own.
    The optimiser then runs at ``lr``: a resumed run may set a new rate.
    """
    actor.load_state_dict(state["actor"])
    critic.load_state_dict(state["critic"])
    optimizer.load_state_dict(state["optimizer"])
    for group in optimizer.param_groups:
        group["lr"] = lr


def next_batch(batches: Iterator[TensorDictBase], threads: int | None) -> TensorDictBase:
    """The next collected batch, with torch limited to ``threads`` threads meanwhile.

    The per-step batches of collection are small: extra threads cost more than they give
    there, while the update that follows wants them all.
    """
    previous = torch.get_num_threads()
    if threads:
        torch.set_num_threads(threads)
    try:
        return next(batches)
    finally:
        torch.set_num_threads(previous)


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


def collection_policy(actor: nn.Module, critic: nn.Module) -> TensorDictSequential | StepPolicy:
    """The actor followed by the part of the critic it does not already compute, run per
    step by :class:`~torchrl_goexplore.modules.step_policy.StepPolicy` (the same entries and
    values, less tensordict work) when it can.

    When the critic starts with modules of the actor (a shared torso and GRU), those are
    skipped so that collection runs them once.
    """
    shared = {id(m) for m in actor.modules()}
    parts = list(critic.module) if isinstance(critic, TensorDictSequential) else [critic]
    while parts and id(parts[0]) in shared:
        parts.pop(0)
    policy = TensorDictSequential(actor, *parts)
    return StepPolicy(policy) if StepPolicy.supports(policy) else policy


def make_loss(actor: nn.Module, critic: nn.Module, ppo: PPOConfig) -> PPOSILLoss:
    """:class:`~torchrl_goexplore.objectives.PPOSILLoss` with ``ppo``'s weights, the SIL
    keys of the SIL actors (``demo_action``, ``demo_return``) and TorchRL's GAE on the
    values recorded during collection (``value_network=None``; the trainer fills
    ``("next", "state_value")`` with :func:`next_state_values`).

    Raises:
        ValueError: ``ppo.gamma`` is not set (a robustification config takes it from its
            task: ``config.resolved(task)``).

    Examples:
        >>> from torchrl.modules import MLP, ProbabilisticActor, ValueOperator
        >>> from tensordict.nn import TensorDictModule
        >>> from torch.distributions import Categorical
        >>> actor = ProbabilisticActor(
        ...     TensorDictModule(MLP(out_features=2), ["observation"], ["logits"]),
        ...     in_keys=["logits"], distribution_class=Categorical, return_log_prob=True)
        >>> critic = ValueOperator(MLP(out_features=1), in_keys=["observation"])
        >>> loss = make_loss(actor, critic, PPOConfig(gamma=0.99))
        >>> loss.tensor_keys.returns, loss.value_estimator.value_network is None
        ('demo_return', True)
    """
    if ppo.gamma is None:
        raise ValueError(
            "ppo.gamma is None: give a discount (robustification: config.resolved(task))"
        )
    loss = PPOSILLoss(
        actor,
        critic,
        clip_epsilon=ppo.clip_epsilon,
        clip_value=ppo.clip_value,
        entropy_coeff=ppo.entropy_coeff,
        critic_coeff=ppo.critic_coeff,
        l2_coeff=ppo.l2_coeff,
        sil_coef=ppo.sil_coef,
        sil_value_coef=ppo.sil_value_coef,
        sil_entropy_coef=ppo.sil_entropy_coef,
        gamma=ppo.gamma,
        lmbda=ppo.lmbda,
        bootstrap_truncated=ppo.bootstrap_truncated,
    )
    loss.set_keys(sil_action="demo_action", returns="demo_return")
    loss.make_value_estimator(
        ValueEstimators.GAE,
        gamma=ppo.gamma,
        lmbda=ppo.lmbda,
        value_network=None,
        vectorized=ppo.vectorized_gae,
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


def join_row_groups(
    first: TensorDictBase, second: TensorDictBase, mask_keys: tuple[NestedKey, ...]
) -> TensorDictBase:
    """Two ``[rows, time]`` batches of different lengths as one: the shorter padded by
    repeating its last step with ``mask_keys`` False, then the rows of ``second`` after
    those of ``first``.

    Examples:
        >>> from tensordict import TensorDict
        >>> a = TensorDict({"t": torch.arange(4).reshape(1, 4),
        ...     "loss_mask": torch.ones(1, 4, dtype=torch.bool)}, [1, 4])
        >>> b = TensorDict({"t": torch.arange(2).reshape(1, 2),
        ...     "loss_mask": torch.ones(1, 2, dtype=torch.bool)}, [1, 2])
        >>> joined = join_row_groups(a, b, ("loss_mask",))
        >>> joined["t"].tolist(), joined["loss_mask"][1].tolist()
        ([[0, 1, 2, 3], [0, 1, 1, 1]], [True, True, False, False])
    """
    length = max(first.shape[1], second.shape[1])
    return torch.cat([_padded(first, length, mask_keys), _padded(second, length, mask_keys)])


def _padded(group: TensorDictBase, length: int, mask_keys: tuple[NestedKey, ...]) -> TensorDictBase:
    steps = group.shape[1]
    if steps == length:
        return group
    index = torch.arange(length, device=group.device).clamp_max(steps - 1)
    padded = group[:, index]
    for key in mask_keys:
        mask = padded.get(key, None)
        if mask is not None:
            mask[:, steps:] = False
    return padded


def ppo_sil_update(
    loss: PPOSILLoss,
    optimizer: torch.optim.Optimizer,
    batch: TensorDictBase,
    num_envs: int,
    epochs: int = 4,
    minibatches: int = 1,
    max_grad_norm: float | None = 0.5,
    sil_rows: TensorDictBase | None = None,
) -> dict[str, float]:
    """``epochs`` passes of the loss over a batch whose first ``num_envs`` rows are the
    training envs' (split into ``minibatches`` groups of whole rows, which keeps the GRU
    sequences) and whose other rows are the SIL actors', which join every minibatch (the
    loss tells them apart by their ``sil_mask``); returns the mean of each loss term.

    The batch must hold the advantages (:func:`compute_advantages`). ``sil_rows``, when
    given, are the SIL actors' rows apart from ``batch`` (which then holds the training
    envs' rows only), as when the two are packed to different lengths: they are joined
    here (:func:`join_row_groups`), and the loss cuts the padding again.
    """
    if sil_rows is not None:
        masks = tuple(k for k in (loss.loss_mask_key, loss.tensor_keys.sil_mask) if k)
        batch = join_row_groups(batch[:num_envs], sil_rows, masks)
    sil_index = torch.arange(num_envs, batch.shape[0])
    totals: dict[str, float] = {}
    splits = np.array_split(np.arange(num_envs), minibatches)
    count = 0
    with set_recurrent_mode(True):
        for _ in range(epochs):
            for rows in splits:
                if len(splits) == 1:
                    rows_td = batch
                else:
                    rows_td = batch[torch.cat([torch.as_tensor(rows), sil_index])]
                losses = loss(rows_td)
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
