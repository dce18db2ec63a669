"""Equation 1 of SI section 14: clipped PPO + entropy + L2 + SIL, one TorchRL loss module.

``L = L^PG + w_VF L^VF + w_ENT L^ENT + w_L2 L^L2 + w_SIL L^SIL``

* ``L^PG``, ``L^VF``, ``L^ENT``: TorchRL's :class:`~torchrl.objectives.ClipPPOLoss`, which
  :class:`PPOSILLoss` extends, with a GAE value estimator (``gamma``, ``lmbda``),
  normalised advantages and value clipping. TorchRL clips the value as
  ``max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2)`` with ``R = V_old + A``
  (equation 7); equation 6 of the SI writes the second term with ``A`` in place of ``R``,
  which we read as a typo: with ``A`` the two terms would not estimate the same quantity.
* ``L^L2``: ``sum(theta^2)`` over the actor's and critic's parameters.
* ``L^SIL``: :class:`~torchrl_goexplore.objectives.sil.SILLoss` on the batch's rows of
  replayed demonstration steps (the rows with ``sil_mask`` steps: a SIL actor's).

Transitions whose ``loss_mask`` is ``False`` (demonstration warm-up steps of
:class:`~torchrl_goexplore.robustify.transforms.BackwardStartTransform`) are excluded from
the PPO terms through TorchRL's ``loss_mask_key``, and from the advantage statistics.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import (
    ProbabilisticTensorDictSequential,
    TensorDictModule,
    TensorDictModuleBase,
)
from tensordict.utils import NestedKey
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from torchrl_goexplore.objectives.sil import PASS_VALUE_KEY, SILLoss

__all__ = ["PPOSILLoss", "masked_standardize"]


def masked_standardize(x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """``(x - mean) / std`` with the statistics over the entries where ``mask`` is True.

    Examples:
        >>> x = torch.tensor([[1.0], [3.0], [100.0]])
        >>> masked_standardize(x, torch.tensor([True, True, False])).squeeze(-1).tolist()[:2]
        [-1.0, 1.0]
    """
    if mask is None:
        mask = torch.ones(x.shape[:-1], dtype=torch.bool)
    m = mask.reshape(*mask.shape[: x.dim() - 1], *([1] * (x.dim() - mask.dim()))).expand_as(x)
    m = m.to(x.dtype)
    count = m.sum().clamp_min(1.0)
    mean = (x * m).sum() / count
    std = (((x - mean) ** 2 * m).sum() / count).sqrt().clamp_min(1e-4)
    return (x - mean) / std


class _PassValueCritic(TensorDictModuleBase):
    """The critic, or, in a batch that holds :data:`PASS_VALUE_KEY`, the value that the
    loss's pass over all rows already computed (written where the critic writes it)."""

    def __init__(self, critic: TensorDictModuleBase, value_key: NestedKey) -> None:
        super().__init__()
        self.module, self.value_key = critic, value_key
        self.in_keys, self.out_keys = list(critic.in_keys), list(critic.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        value = tensordict.get(PASS_VALUE_KEY, None)
        if value is None:
            return self.module(tensordict)
        tensordict.set(self.value_key, value)
        return tensordict


class PPOSILLoss(ClipPPOLoss):
    """Clipped PPO + SIL + L2 (equation 1), with the paper's robustification defaults.

    A TorchRL :class:`~torchrl.objectives.ClipPPOLoss` that takes one batch holding the
    training envs' rows and the SIL actors' rows (those with ``sil_mask`` steps, see
    :meth:`split_rows`), adds ``loss_l2`` and the three ``loss_sil_*`` terms, and
    standardises the advantages over the usable transitions only.

    Args:
        actor_network: probabilistic actor.
        critic_network: value network (writes ``state_value``).
        clip_epsilon: PPO ratio clip (0.1).
        clip_value: value clip (0.1).
        entropy_coeff: ``w_ENT`` (1e-5).
        critic_coeff: ``w_VF`` (0.5).
        l2_coeff: ``w_L2`` (1e-7).
        sil_coef, sil_value_coef, sil_entropy_coef: ``w_SIL`` (0.1), ``w_SIL-VF`` (0.01),
            ``w_SIL-ENT`` (1e-5).
        gamma, lmbda: GAE parameters (0.999 / 0.95 on Atari, 0.99 / 0.95 on Fetch).
        bootstrap_truncated: whether the value estimate bootstraps from the last state of
            an episode that was cut (``truncated``: the curriculum's budget or lag test, a
            time limit). ``False`` (the default) treats every episode end as terminal,
            ``done`` masking the bootstrap, as the published runs did: the Go-Explore
            robustification code (uber-research/atari-reset, ``atari_reset/ppo.py``,
            ``Runner.run``) computes ``delta = r + gamma * (1 - done') * V' - V`` with the
            ``done`` the env returns, and its ``ReplayResetEnv`` (``wrappers.py``) returns
            ``done=True`` for the lag cut ("badscore") and the end of the extra frames
            alike. ``True`` uses ``terminated`` instead, so only true terminal states stop
            the bootstrap.
        loss_mask_key: the entry that marks transitions usable in the PPO terms (TorchRL's
            :attr:`~torchrl.objectives.LossModule.loss_mask_key`).
        normalize_advantage: standardise the advantages over the usable transitions.

    The entries it reads are TorchRL's PPO keys (``advantage``, ``value_target``,
    ``value``, ``sample_log_prob``, ``action``, ``reward``, ``done``, ``terminated``) and,
    for the SIL batch, ``sil_action``, ``returns`` and ``sil_mask``; all are set with
    :meth:`set_keys` (see :class:`PPOSILLoss._AcceptedKeys`), which also reaches the value
    estimator and the SIL term. :meth:`make_value_estimator` replaces the estimator
    (e.g. ``value_network=None`` to read values recorded during collection, as the
    trainer does for its recurrent critics); ``bootstrap_truncated`` holds for any
    estimator.

    When the batch has SIL rows, the actor and the critic run once over all of its rows
    (the PPO rows and the SIL rows in one recurrent pass each) and both terms read their
    outputs: split, they would run twice, and a recurrent network's cost on a CPU grows
    with the number of passes more than with their rows.

    A batch that already holds the advantage is used as is; otherwise the value
    estimator computes it. The loss returns every weighted term (``loss_*``, its
    :attr:`out_keys` with TorchRL's PPO diagnostics ``clip_fraction``, ``kl_approx``,
    ``entropy``, ...), whose sum is the loss to minimise.

    Examples:
        >>> from tensordict import TensorDict
        >>> from torch import nn
        >>> from torch.distributions import Categorical
        >>> from torchrl.modules import ProbabilisticActor, ValueOperator
        >>> actor = ProbabilisticActor(
        ...     TensorDictModule(nn.Linear(3, 4), ["observation"], ["logits"]),
        ...     in_keys=["logits"], distribution_class=Categorical, return_log_prob=True)
        >>> critic = ValueOperator(nn.Linear(3, 1), in_keys=["observation"])
        >>> loss = PPOSILLoss(actor, critic, gamma=0.99)
        >>> batch = TensorDict({"observation": torch.randn(6, 3),
        ...     "action": torch.randint(4, (6,)), "action_log_prob": torch.full((6,), -1.4),
        ...     "next": {"observation": torch.randn(6, 3), "reward": torch.ones(6, 1),
        ...              "done": torch.zeros(6, 1, dtype=torch.bool),
        ...              "terminated": torch.zeros(6, 1, dtype=torch.bool)}}, [6])
        >>> batch["demo_action"] = torch.tensor([0, 0, 0, 0, 0, 1])
        >>> batch["demo_return"] = torch.ones(6, 1)
        >>> batch["sil_mask"] = torch.arange(6) >= 4      # the last two: replayed SIL steps
        >>> batch["loss_mask"] = torch.arange(6) < 4
        >>> loss.set_keys(sil_action="demo_action", returns="demo_return")
        >>> out = loss(batch)
        >>> sorted(k for k in out.keys() if k.startswith("loss_"))  # doctest: +NORMALIZE_WHITESPACE
        ['loss_critic', 'loss_entropy', 'loss_l2', 'loss_objective',
         'loss_sil_entropy', 'loss_sil_policy', 'loss_sil_value']
    """

    @dataclass
    class _AcceptedKeys(ClipPPOLoss._AcceptedKeys):
        """Configurable tensordict keys: TorchRL's PPO keys and the SIL batch's.

        Attributes:
            sil_action: the replayed action of the SIL batch ("action").
            returns: the discounted return of the SIL batch ("returns").
            sil_mask: the optional entry selecting the SIL batch's steps ("sil_mask").
        """

        sil_action: NestedKey = "action"
        returns: NestedKey = "returns"
        sil_mask: NestedKey = "sil_mask"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys

    def __init__(
        self,
        actor_network: ProbabilisticTensorDictSequential,
        critic_network: TensorDictModule,
        *,
        clip_epsilon: float = 0.1,
        clip_value: float = 0.1,
        entropy_coeff: float = 1e-5,
        critic_coeff: float = 0.5,
        l2_coeff: float = 1e-7,
        sil_coef: float = 0.1,
        sil_value_coef: float = 0.01,
        sil_entropy_coef: float = 1e-5,
        gamma: float = 0.999,
        lmbda: float = 0.95,
        bootstrap_truncated: bool = False,
        loss_mask_key: NestedKey | None = "loss_mask",
        normalize_advantage: bool = True,
    ) -> None:
        if l2_coeff < 0:
            raise ValueError(f"l2_coeff must be >= 0, got {l2_coeff}")
        if not isinstance(bootstrap_truncated, bool):
            raise TypeError(f"bootstrap_truncated must be a bool, got {bootstrap_truncated!r}")
        super().__init__(
            actor_network,
            _PassValueCritic(critic_network, "state_value"),
            clip_epsilon=clip_epsilon,
            clip_value=clip_value,
            entropy_coeff=entropy_coeff,
            critic_coeff=critic_coeff,
            normalize_advantage=normalize_advantage,
        )
        self.sil = SILLoss(
            actor_network,
            critic_network,
            sil_coef=sil_coef,
            value_coef=sil_value_coef,
            entropy_coef=sil_entropy_coef,
        )
        self.l2_coeff = l2_coeff
        self._bootstrap_truncated = bootstrap_truncated
        self.loss_mask_key = loss_mask_key
        self._gae_params = {"gamma": gamma, "lmbda": lmbda}

    def _default_value_estimator(self) -> None:
        # built on first use, as TorchRL's losses do, so that set_keys may come first
        self.make_value_estimator(
            ValueEstimators.GAE, **self._gae_params, device=self._default_device
        )

    @property
    def bootstrap_truncated(self) -> bool:
        """Whether truncated episode ends bootstrap from their last state (see the class)."""
        return self._bootstrap_truncated

    @bootstrap_truncated.setter
    def bootstrap_truncated(self, value: bool) -> None:
        if not isinstance(value, bool):
            raise TypeError(f"bootstrap_truncated must be a bool, got {value!r}")
        self._bootstrap_truncated = value
        self._forward_value_estimator_keys()

    def make_value_estimator(self, value_type: ValueEstimators = None, **hyperparams):
        """TorchRL's :meth:`~torchrl.objectives.ClipPPOLoss.make_value_estimator`, with
        this loss's keys and its ``bootstrap_truncated`` applied to the new estimator."""
        super().make_value_estimator(value_type, **hyperparams)
        self._forward_value_estimator_keys()
        return self

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        super()._forward_value_estimator_keys(**kwargs)
        estimator = getattr(self, "_value_estimator", None)
        if estimator is not None and not getattr(self, "_bootstrap_truncated", False):
            # the estimator's "terminated" entry becomes done: every episode end is terminal
            estimator.set_keys(terminated=self.tensor_keys.done)
        critic = self._modules.get("critic_network")
        if isinstance(critic, _PassValueCritic):
            critic.value_key = self.tensor_keys.value
        if "sil" in self._modules:  # PPOLoss.__init__ sets keys before the SIL term exists
            self.sil.set_keys(
                action=self.tensor_keys.sil_action,
                returns=self.tensor_keys.returns,
                value=self.tensor_keys.value,
                mask=self.tensor_keys.sil_mask,
            )

    def _standardize_advantage(
        self, advantage: torch.Tensor, tensordict: TensorDictBase
    ) -> torch.Tensor:
        """Advantage statistics over the transitions the loss uses (its loss masks)."""
        mask = None
        for key in self._loss_mask_keys():
            entry = tensordict.get(key, None)
            if entry is not None:
                entry = entry.reshape(advantage.shape[:-1])
                mask = entry if mask is None else mask & entry
        return masked_standardize(advantage, mask)

    def l2(self) -> torch.Tensor:
        """``sum(theta^2)`` over the (unique) actor and critic parameters."""
        total = torch.zeros(())
        for p in self.parameters():
            total = total + p.pow(2).sum()
        return total

    def _set_in_keys(self) -> None:
        super()._set_in_keys()
        keys = set(self._in_keys)
        keys.update((self.tensor_keys.sil_action, self.tensor_keys.returns))
        keys.update(k for k in (self.tensor_keys.sil_mask, self.loss_mask_key) if k is not None)
        self._in_keys = list(keys)

    @property
    def out_keys(self) -> list[NestedKey]:
        if self._out_keys is None:
            keys = list(super().out_keys)
            if self.loss_critic and self.log_explained_variance:  # TorchRL's list omits it
                keys.append("explained_variance")
            self._out_keys = [*keys, "loss_l2", *self.sil.out_keys]
        return self._out_keys

    @out_keys.setter
    def out_keys(self, values: list[NestedKey]) -> None:
        self._out_keys = values

    def split_rows(
        self, tensordict: TensorDictBase
    ) -> tuple[TensorDictBase, TensorDictBase | None]:
        """The PPO rows and the SIL rows (``None`` if none) of a batch.

        A row (an entry of the first batch dimension: a sequence of a ``[rows, time]``
        batch, a step of a flat one) is a SIL row when any of its steps has ``sil_mask``.
        The rows come out as views when the SIL rows are the last ones (the layout of the
        library's collectors). Of a ``[rows, time]`` batch that holds its advantages, the
        steps after a group's last used step (``loss_mask`` for PPO, ``sil_mask`` for SIL:
        padding, exploration steps) are cut, since they reach no loss term.

        Raises:
            ValueError: a batch without a PPO row.
        """
        rows = self._sil_rows(tensordict)
        if rows is None:
            return self._trimmed(tensordict, self.loss_mask_key), None
        count = int(rows.sum())
        if count == 0:
            return self._trimmed(tensordict, self.loss_mask_key), None
        first = tensordict.shape[0] - count
        if first == 0:
            raise ValueError(
                f"every row of the batch has {self.tensor_keys.sil_mask!r} steps: the loss "
                "needs PPO rows too (rows without SIL steps)"
            )
        if bool(rows[first:].all()):
            ppo, sil = tensordict[:first], tensordict[first:]
        else:
            ppo, sil = tensordict[~rows], tensordict[rows]
        return (
            self._trimmed(ppo, self.loss_mask_key),
            self._trimmed(sil, self.tensor_keys.sil_mask),
        )

    def _sil_rows(self, tensordict: TensorDictBase) -> torch.Tensor | None:
        """Which rows have ``sil_mask`` steps (``None``: no mask, or no rows)."""
        mask = tensordict.get(self.tensor_keys.sil_mask, None)
        if mask is None or tensordict.batch_dims == 0:
            return None
        return mask.reshape(tensordict.shape[0], -1).any(dim=1)

    def _has_ppo_and_sil_rows(self, tensordict: TensorDictBase) -> bool:
        rows = self._sil_rows(tensordict)
        return rows is not None and bool(rows.any()) and not bool(rows.all())

    def _trimmed(self, group: TensorDictBase, mask_key: NestedKey | None) -> TensorDictBase:
        """``group`` without its trailing time steps that ``mask_key`` leaves out."""
        if group.batch_dims != 2 or mask_key is None or self.tensor_keys.advantage not in group:
            return group
        mask = group.get(mask_key, None)
        if mask is None:
            return group
        used = mask.reshape(*group.shape, -1).any(dim=-1).any(dim=0).nonzero()
        end = int(used[-1]) + 1 if len(used) else 1
        return group if end == group.shape[1] else group[:, :end]

    def network_outputs(self, tensordict: TensorDictBase) -> TensorDictBase:
        """A shallow copy of ``tensordict`` with the actor's distribution parameters and
        the critic's value (under :data:`~torchrl_goexplore.objectives.sil.PASS_VALUE_KEY`;
        the recorded value, which the value clip compares with, stays) of all its rows,
        each network run once; the loss terms then read them instead of running the
        networks."""
        data = tensordict.copy()
        with self.actor_network_params.to_module(self.actor_network):
            data = self.actor_network.get_dist_params(data)
        scratch = data.copy()  # the critic writes its value over the recorded one
        with self.critic_network_params.to_module(self.critic_network):
            value = self.critic_network.module(scratch).get(self.tensor_keys.value)
        data.set(PASS_VALUE_KEY, value)
        return data

    def _get_cur_log_prob(self, tensordict: TensorDictBase, params=None):
        """TorchRL's log-probability of the taken actions; on a batch that
        :meth:`network_outputs` filled, from the distribution parameters it computed."""
        if params is not None or PASS_VALUE_KEY not in tensordict.keys():
            return super()._get_cur_log_prob(tensordict, params)
        dist = self.actor_network.build_dist_from_params(tensordict)
        action = tensordict.get(self.tensor_keys.action)
        if action.requires_grad:
            raise RuntimeError(f"tensordict stored {self.tensor_keys.action} requires grad.")
        return dist.log_prob(action), dist, False

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """The weighted loss terms of one batch: PPO on its PPO rows, SIL on its SIL rows
        (:meth:`split_rows`), L2 on the parameters.

        Returns:
            a tensordict of batch size ``[]`` with every ``loss_*`` term (their sum is the
            loss to minimise) and TorchRL's PPO diagnostics.
        """
        if self._has_ppo_and_sil_rows(tensordict):
            tensordict = self.network_outputs(tensordict)
        ppo, sil = self.split_rows(tensordict)
        out = super().forward(ppo)
        out.set("loss_l2", self.l2_coeff * self.l2())
        if sil is not None:
            out.update(self.sil(sil))
        else:  # the same terms in every batch, so that their logs line up
            zero = torch.zeros((), device=out.get("loss_l2").device)
            out.update({key: zero for key in self.sil.out_keys})
        return out
