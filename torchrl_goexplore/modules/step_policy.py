"""StepPolicy: one collection step of a TensorDict policy on plain tensors.

A collector calls its policy once per env step on a ``[B]`` tensordict. A policy made of
``TensorDictModule`` s, ``GRUModule`` s and a ``ProbabilisticActor`` reads and writes a
tensordict in every module (and the ``GRUModule`` reshapes it twice); with the small
networks of robustification and ``B`` of about ten that costs more than the arithmetic.
:class:`StepPolicy` runs the same modules on a dict of tensors and writes the results once.
The distribution and its sampling stay the policy's own
(its ``ProbabilisticTensorDictModule`` runs on a tensordict of the distribution's
parameters), so actions, log-probabilities and every intermediate entry are those the
policy writes, from the same random draws.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from tensordict import NestedKey, TensorDict, TensorDictBase
from tensordict.nn import (
    ProbabilisticTensorDictModule,
    TensorDictModule,
    TensorDictModuleBase,
    TensorDictSequential,
)
from torchrl.modules import GRUModule

from torchrl_goexplore.modules.policies import SharedTorsoCritic

__all__ = ["StepPolicy"]

_Values = dict[NestedKey, torch.Tensor]
_Step = Callable[[TensorDictBase, _Values], None]


def _get(td: TensorDictBase, values: _Values, key: NestedKey, default: Any = ...) -> Any:
    if key in values:
        return values[key]
    if default is ...:
        return td.get(key)
    return td.get(key, default)


def _module_step(module: TensorDictModule) -> _Step:
    if module.inplace is not True or getattr(module, "method", None) is not None:
        raise TypeError(f"StepPolicy runs in-place TensorDictModules only, got {module}")
    in_keys, out_keys, net = list(module.in_keys), list(module.out_keys), module.module

    def step(td: TensorDictBase, values: _Values) -> None:
        out = net(*[_get(td, values, k) for k in in_keys])
        if not isinstance(out, tuple):
            out = (out,)
        if len(out) != len(out_keys):
            raise RuntimeError(f"{len(out)} outputs for the out_keys {out_keys}")
        values.update(zip(out_keys, out, strict=True))

    return step


def _gru_step(module: GRUModule) -> _Step:
    """``GRUModule`` in step mode: the hidden state is zeroed where ``is_init``."""
    if module.recurrent_mode:
        raise TypeError("StepPolicy runs GRUModules in step mode (recurrent_mode=False)")
    (value_key, hidden_key), out_keys = module.in_keys[:2], list(module.out_keys)
    gru = module.gru
    shape = (gru.num_layers * (2 if gru.bidirectional else 1), gru.hidden_size)

    def step(td: TensorDictBase, values: _Values) -> None:
        value = _get(td, values, value_key)
        hidden = _get(td, values, hidden_key, None)
        batch = value.shape[0]
        if hidden is None:
            hidden = value.new_zeros(batch, *shape)
        else:
            is_init = _get(td, values, "is_init").reshape(batch)
            if is_init.any():
                hidden = torch.where(is_init.view(batch, 1, 1), 0, hidden)
        y, hidden = gru(value.unsqueeze(1), hidden.transpose(0, 1).contiguous())
        values[out_keys[0]] = y[:, 0]
        values[out_keys[1]] = hidden.transpose(0, 1)

    return step


def _probabilistic_step(module: ProbabilisticTensorDictModule) -> _Step:
    in_keys, out_keys = list(module.in_keys), list(module.out_keys)

    def step(td: TensorDictBase, values: _Values) -> None:
        params = TensorDict(
            {k: _get(td, values, k) for k in in_keys}, batch_size=td.batch_size, device=td.device
        )
        out = module(params)
        values.update((k, out.get(k)) for k in out_keys)

    return step


def _shared_critic_step(module: SharedTorsoCritic) -> _Step:
    body, head = _steps(module.body), _steps(module.head)
    features = module.features_key

    def step(td: TensorDictBase, values: _Values) -> None:
        if features not in values and features not in td.keys():
            for s in body:
                s(td, values)
        for s in head:
            s(td, values)

    return step


def _steps(module: Any) -> list[_Step]:
    """The steps of ``module``, in order (raises ``TypeError`` for parts it cannot run)."""
    if isinstance(module, GRUModule):
        return [_gru_step(module)]
    if isinstance(module, SharedTorsoCritic):
        return [_shared_critic_step(module)]
    if isinstance(module, ProbabilisticTensorDictModule):
        return [_probabilistic_step(module)]
    if isinstance(module, TensorDictSequential):
        if getattr(module, "partial_tolerant", False) or getattr(
            module, "_select_before_return", False
        ):
            raise TypeError("StepPolicy runs TensorDictSequentials that return every entry")
        return [s for m in module.module for s in _steps(m)]
    if type(module) is TensorDictModule:
        return [_module_step(module)]
    raise TypeError(f"StepPolicy cannot run a {type(module).__name__}")


class StepPolicy(TensorDictModuleBase):
    """Runs ``policy`` for one step of a ``[B]`` tensordict on plain tensors.

    ``policy`` may nest ``TensorDictSequential`` s (``ProbabilisticActor`` included) of
    plain in-place ``TensorDictModule`` s, ``GRUModule`` s in step mode,
    ``ProbabilisticTensorDictModule`` s and
    :class:`~torchrl_goexplore.modules.SharedTorsoCritic` s. It shares the policy's
    parameters; the output holds the entries the policy writes, with its values.
    Tensordicts that are not one-dimensional go to ``policy`` itself.

    Raises:
        TypeError: ``policy`` holds another kind of module (:meth:`supports` tells).

    Examples:
        >>> from torchrl_goexplore.modules import make_fetch_actor_critic
        >>> actor, critic, _ = make_fetch_actor_critic(28)
        >>> policy = TensorDictSequential(actor, critic)
        >>> td = TensorDict({"observation_vector": torch.randn(3, 28),
        ...                  "is_init": torch.ones(3, 1, dtype=torch.bool)}, [3])
        >>> _ = torch.manual_seed(0)
        >>> slow = policy(td.clone())
        >>> _ = torch.manual_seed(0)
        >>> fast = StepPolicy(policy)(td.clone())
        >>> bool((slow["action"] == fast["action"]).all()), set(slow.keys()) == set(fast.keys())
        (True, True)
    """

    def __init__(self, policy: TensorDictModuleBase) -> None:
        super().__init__()
        self._run = _steps(policy)
        self.policy = policy
        self.in_keys = list(policy.in_keys)
        self.out_keys = list(policy.out_keys)

    def __getstate__(self) -> dict[str, Any]:
        # the steps are closures: collector workers receive the policy and rebuild them
        state = self.__dict__.copy()
        state.pop("_run", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        self._run = _steps(self.policy)

    @staticmethod
    def supports(policy: Any) -> bool:
        """Whether :class:`StepPolicy` can run ``policy``."""
        try:
            _steps(policy)
        except TypeError:
            return False
        return True

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if tensordict.ndim != 1:
            return self.policy(tensordict)
        values: _Values = {}
        for step in self._run:
            step(tensordict, values)
        for key, value in values.items():
            tensordict.set(key, value)
        return tensordict
