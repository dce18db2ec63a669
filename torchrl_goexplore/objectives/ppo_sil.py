"""Equation 1 of SI section 14: clipped PPO + entropy + L2 + SIL, one module, one call.

``L = L^PG + w_VF L^VF + w_ENT L^ENT + w_L2 L^L2 + w_SIL L^SIL``

* ``L^PG``, ``L^VF``, ``L^ENT``: TorchRL's :class:`~torchrl.objectives.ClipPPOLoss` with a
  GAE value estimator (``gamma``, ``lmbda``), normalised advantages and value clipping.
  TorchRL clips the value as ``max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2)``
  with ``R = V_old + A`` (equation 7); equation 6 of the SI writes the second term with
  ``A`` in place of ``R``, which we read as a typo: with ``A`` the two terms would not
  estimate the same quantity.
* ``L^L2``: ``sum(theta^2)`` over the actor's and critic's parameters.
* ``L^SIL``: :class:`~torchrl_goexplore.objectives.sil.SILLoss` on a separate batch of
  replayed demonstration steps.

Transitions whose ``loss_mask`` is ``False`` (demonstration warm-up steps of
:class:`~torchrl_goexplore.robustify.transforms.BackwardStartTransform`) are excluded from
the PPO terms through TorchRL's ``loss_mask_key``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModule
from torch import nn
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


class PPOSILLoss(nn.Module):
    """Clipped PPO + SIL + L2 (equation 1), with the paper's robustification defaults.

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
        loss_mask_key: the entry that marks transitions usable in the PPO terms.
        normalize_advantage: standardise the advantages over the usable transitions.

    A batch that already holds ``advantage`` and ``value_target`` (computed by the trainer,
    e.g. from the values a recurrent policy recorded during collection) is used as is;
    otherwise the GAE estimator computes them.

    Call it with the PPO batch and, optionally, a SIL batch; it returns every weighted term
    (``loss_*``), whose sum is the loss to minimise.
    """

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
        loss_mask_key: str | None = "loss_mask",
        normalize_advantage: bool = True,
    ) -> None:
        super().__init__()
        if l2_coeff < 0:
            raise ValueError(f"l2_coeff must be >= 0, got {l2_coeff}")
        self.ppo = ClipPPOLoss(
            actor_network,
            critic_network,
            clip_epsilon=clip_epsilon,
            clip_value=clip_value,
            entropy_coeff=entropy_coeff,
            critic_coeff=critic_coeff,
            normalize_advantage=False,  # done here, over the unmasked transitions only
        )
        self.ppo.make_value_estimator(ValueEstimators.GAE, gamma=gamma, lmbda=lmbda)
        self.ppo.loss_mask_key = loss_mask_key
        self.sil = SILLoss(
            actor_network,
            critic_network,
            sil_coef=sil_coef,
            value_coef=sil_value_coef,
            entropy_coef=sil_entropy_coef,
            mask_key="sil_mask",
        )
        self.l2_coeff = l2_coeff
        self.normalize_advantage = normalize_advantage
        self._networks = nn.ModuleList([actor_network, critic_network])

    def l2(self) -> torch.Tensor:
        """``sum(theta^2)`` over the (unique) actor and critic parameters."""
        seen, total = set(), torch.zeros(())
        for p in self._networks.parameters():
            if id(p) not in seen:
                seen.add(id(p))
                total = total + p.pow(2).sum()
        return total

    def forward(
        self, ppo_batch: TensorDictBase, sil_batch: TensorDictBase | None = None
    ) -> TensorDictBase:
        ppo_batch = ppo_batch.clone(False)
        if "advantage" not in ppo_batch.keys():
            with torch.no_grad():
                self.ppo.value_estimator(ppo_batch)
        if self.normalize_advantage:
            mask = ppo_batch.get(self.ppo.loss_mask_key, None) if self.ppo.loss_mask_key else None
            ppo_batch.set("advantage", masked_standardize(ppo_batch.get("advantage"), mask))
        out = self.ppo(ppo_batch)
        losses = {k: v for k, v in out.items() if k.startswith("loss_")}
        losses["loss_l2"] = self.l2_coeff * self.l2()
        if sil_batch is not None and sil_batch.numel() > 0:
            losses.update(self.sil(sil_batch).items())
        return TensorDict(losses, batch_size=[])
