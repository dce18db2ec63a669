"""Self-imitation loss of SI section 14, equations 8-10.

For tuples ``(s, a, R)`` replayed from demonstrations (``R`` the discounted return from
``s``):

* policy term ``-log pi(a|s) * max(0, R - V_old(s))`` (equation 9);
* value term ``0.5 * max(0, R - V(s))^2`` (equation 10);
* entropy term: minus the entropy of the current policy on the replayed states.

``L^SIL = L^SIL-PG + w_SIL-VF * L^SIL-VF + w_SIL-ENT * L^SIL-ENT`` (equation 8), and the
module reports each term already multiplied by ``sil_coef`` (``w_SIL`` of equation 1), so
that summing its ``loss_*`` outputs gives ``w_SIL * L^SIL``.

``V_old`` is the value of the parameters before the update: the module evaluates the
critic once and uses the detached value in the policy term, as Oh et al. (2018) do, so the
policy term carries no gradient into the critic.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModule, TensorDictParams
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule

__all__ = ["PASS_VALUE_KEY", "SILLoss"]

#: The entry of a batch whose networks' outputs a loss computed beforehand, in one pass over
#: all of its rows: it holds the critic's current value, and the actor's distribution
#: parameters (``logits``, or ``loc`` and ``scale``) are then current too, so the loss terms
#: build the distribution from them instead of running the networks again.
#: :class:`~torchrl_goexplore.objectives.PPOSILLoss` writes it; a user's batch never holds it.
PASS_VALUE_KEY = "_pass_state_value"


class SILLoss(LossModule):
    """The SIL loss as a TorchRL ``LossModule``.

    Args:
        actor_network: a probabilistic actor (``ProbabilisticTensorDictSequential``) whose
            distribution gives ``log_prob`` of the replayed action.
        critic_network: a module writing the state value (``value`` key).
        sil_coef: ``w_SIL`` (0.1 in the paper).
        value_coef: ``w_SIL-VF`` (0.01).
        entropy_coef: ``w_SIL-ENT`` (1e-5).

    The entries it reads are set with :meth:`set_keys` (see :class:`SILLoss._AcceptedKeys`);
    the ``mask`` entry is optional: when the batch holds it, only the steps where it is
    True count (a SIL actor's ``"sil_mask"``), otherwise every step does.

    Examples:
        >>> import torch
        >>> from torch import nn
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl.modules import ProbabilisticActor, ValueOperator
        >>> from torch.distributions import Categorical
        >>> actor = ProbabilisticActor(
        ...     TensorDictModule(nn.Linear(3, 4), ["observation"], ["logits"]),
        ...     in_keys=["logits"], distribution_class=Categorical, return_log_prob=True)
        >>> critic = ValueOperator(nn.Linear(3, 1), in_keys=["observation"])
        >>> loss = SILLoss(actor, critic)
        >>> data = TensorDict({"observation": torch.randn(5, 3),
        ...     "action": torch.randint(4, (5,)), "returns": torch.randn(5, 1)}, [5])
        >>> out = loss(data)
        >>> sorted(out.keys())
        ['loss_sil_entropy', 'loss_sil_policy', 'loss_sil_value']
        >>> loss.set_keys(returns="demo_return", mask="valid")
        >>> data = data.rename_key_("returns", "demo_return")
        >>> data["valid"] = torch.arange(5) < 3
        >>> sorted(loss(data).keys())
        ['loss_sil_entropy', 'loss_sil_policy', 'loss_sil_value']
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys.

        Attributes:
            action: the replayed action ("action").
            returns: the discounted return ``R`` ("returns").
            value: the critic's output ("state_value").
            mask: the optional boolean entry selecting the steps that count ("sil_mask").
        """

        action: NestedKey = "action"
        returns: NestedKey = "returns"
        value: NestedKey = "state_value"
        mask: NestedKey = "sil_mask"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    out_keys = ["loss_sil_policy", "loss_sil_value", "loss_sil_entropy"]

    actor_network: TensorDictModule
    actor_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    critic_network: TensorDictModule
    critic_network_params: TensorDictParams
    target_critic_network_params: TensorDictParams

    def __init__(
        self,
        actor_network: ProbabilisticTensorDictSequential,
        critic_network: TensorDictModule,
        *,
        sil_coef: float = 0.1,
        value_coef: float = 0.01,
        entropy_coef: float = 1e-5,
    ) -> None:
        super().__init__()
        for name, value in (
            ("sil_coef", sil_coef),
            ("value_coef", value_coef),
            ("entropy_coef", entropy_coef),
        ):
            if value < 0:
                raise ValueError(f"{name} must be >= 0, got {value}")
        self.convert_to_functional(actor_network, "actor_network")
        self.convert_to_functional(critic_network, "critic_network")
        self.sil_coef, self.value_coef, self.entropy_coef = sil_coef, value_coef, entropy_coef

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        """SIL uses stored returns, not a value estimator: there are no keys to forward."""

    @property
    def in_keys(self) -> list[NestedKey]:
        keys = {self.tensor_keys.action, self.tensor_keys.returns}
        keys.update(self.actor_network.in_keys)
        keys.update(self.critic_network.in_keys)
        return list(keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        data = tensordict.copy()
        action = data.get(self.tensor_keys.action)
        returns = data.get(self.tensor_keys.returns)
        value = data.get(PASS_VALUE_KEY, None)
        if value is None:
            with self.actor_network_params.to_module(self.actor_network):
                dist = self.actor_network.get_dist(data)
            with self.critic_network_params.to_module(self.critic_network):
                value = self.critic_network(data).get(self.tensor_keys.value)
        else:  # the networks already ran on these rows (see PASS_VALUE_KEY)
            dist = self.actor_network.build_dist_from_params(data)
        log_prob = dist.log_prob(action)
        value = value.reshape(returns.shape)
        advantage = (returns - value).clamp(min=0.0)
        weight = torch.ones_like(returns)
        mask = data.get(self.tensor_keys.mask, None)
        if mask is not None:
            weight = mask.reshape(returns.shape).to(returns.dtype)
        count = weight.sum().clamp_min(1.0)

        def mean(x: torch.Tensor) -> torch.Tensor:
            return (x.reshape(returns.shape) * weight).sum() / count

        policy = -mean(log_prob.reshape(returns.shape) * advantage.detach())
        value_loss = 0.5 * mean(advantage.pow(2))
        entropy = mean(_entropy(dist, log_prob))
        c = self.sil_coef
        return TensorDict(
            {
                "loss_sil_policy": c * policy,
                "loss_sil_value": c * self.value_coef * value_loss,
                "loss_sil_entropy": -c * self.entropy_coef * entropy,
            },
            batch_size=[],
        )


def _entropy(dist: torch.distributions.Distribution, log_prob: torch.Tensor) -> torch.Tensor:
    try:
        return dist.entropy()
    except NotImplementedError:  # e.g. tanh-transformed Gaussians: one-sample estimate
        return -dist.log_prob(dist.rsample())
