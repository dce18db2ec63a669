"""Equation 1 of SI section 14: clipped PPO + entropy + L2 + SIL, one TorchRL loss module.

``L = L^PG + w_VF L^VF + w_ENT L^ENT + w_L2 L^L2 + w_SIL L^SIL``

* ``L^PG``, ``L^VF``, ``L^ENT``: TorchRL's :class:`~torchrl.objectives.ClipPPOLoss`, which
  :class:`PPOSILLoss` extends, with a GAE value estimator (``gamma``, ``lmbda``),
  normalised advantages and value clipping. TorchRL clips the value as
  ``max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2)`` with ``R = V_old + A``
  (equation 7); equation 6 of the SI writes the second term with ``A`` in place of ``R``,
  which we read as a typo: with ``A`` the two terms would not estimate the same quantity.
* ``L^L2``: ``sum(theta^2)`` over the actor's and critic's parameters.
* ``L^SIL``: :class:`~torchrl_goexplore.objectives.sil.SILLoss` on a separate batch of
  replayed demonstration steps.

Transitions whose ``loss_mask`` is ``False`` (demonstration warm-up steps of
:class:`~torchrl_goexplore.robustify.transforms.BackwardStartTransform`) are excluded from
the PPO terms through TorchRL's ``loss_mask_key``, and from the advantage statistics.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModule
from tensordict.utils import NestedKey
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from torchrl_goexplore.objectives.sil import SILLoss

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


class PPOSILLoss(ClipPPOLoss):
    """Clipped PPO + SIL + L2 (equation 1), with the paper's robustification defaults.

    A TorchRL :class:`~torchrl.objectives.ClipPPOLoss` whose forward also takes the SIL
    batch, adds ``loss_l2`` and the three ``loss_sil_*`` terms, and standardises the
    advantages over the usable transitions only.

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

    A batch that already holds the advantage is used as is; otherwise the value
    estimator computes it. Call the loss with the PPO batch and, optionally, a SIL batch;
    it returns every weighted term (``loss_*``), whose sum is the loss to minimise, and
    TorchRL's PPO diagnostics (``clip_fraction``, ``kl_approx``, ``entropy``, ...).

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
        ...     "loss_mask": torch.ones(6, dtype=torch.bool),
        ...     "next": {"observation": torch.randn(6, 3), "reward": torch.ones(6, 1),
        ...              "done": torch.zeros(6, 1, dtype=torch.bool),
        ...              "terminated": torch.zeros(6, 1, dtype=torch.bool)}}, [6])
        >>> sil = TensorDict({"observation": torch.randn(2, 3),
        ...     "demo_action": torch.tensor([0, 1]), "demo_return": torch.ones(2, 1)}, [2])
        >>> loss.set_keys(sil_action="demo_action", returns="demo_return")
        >>> out = loss(batch, sil)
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
            critic_network,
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

    def forward(
        self, tensordict: TensorDictBase, sil_batch: TensorDictBase | None = None
    ) -> TensorDictBase:
        out = super().forward(tensordict)
        out.set("loss_l2", self.l2_coeff * self.l2())
        if sil_batch is not None and sil_batch.numel() > 0:
            out.update(self.sil(sil_batch))
        return out
