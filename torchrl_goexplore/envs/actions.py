"""Action transforms shared by the systems: sticky actions and actuator noise on policy
steps (:class:`StochasticActions`), and the record of the action executed
(:class:`ExecutedAction`).

TorchRL has no transform that repeats the previously executed action with a probability, or
that leaves demonstration replays (``loss_mask=False``) deterministic: both are needed by
robustification (SI 13) and by policy-based Go-Explore (SI 10).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs import Transform

from torchrl_goexplore.envs.per_env import per_env, per_env_seeds, reset_rows

__all__ = ["ExecutedAction", "StochasticActions"]


class StochasticActions(Transform):
    """Sticky actions and Gaussian actuator noise on policy steps only (SI 10 and 13).

    With probability ``sticky_prob`` the env repeats the action it executed last instead of
    the new one; continuous actions also get ``N(0, noise_std^2)`` noise, clipped to the
    action bounds. Steps whose root ``loss_mask`` is ``False`` (demonstration replays) are
    executed as given, since replayed transitions cannot be stochastic (Algorithm 2, line 29).
    The collected ``action`` stays the policy's; only the executed one changes.

    Put it *before* :class:`BackwardStartTransform` in a ``Compose``: inverse transforms
    run last-to-first, so it then sees the action the demonstration replay chose.

    On an env of batch size ``[B]`` each env keeps its own previous action and generator
    (env ``i`` seeded with ``seed[i]``, or ``seed + i`` from one seed), so env ``i`` of the
    batch draws what a lone env with that seed draws; ``sticky_prob`` may differ per env.

    Args:
        sticky_prob: probability of repeating the previous executed action (one value, or
            one per env of the batch).
        noise_std: standard deviation of the Gaussian noise (continuous actions).
        seed: seed of the draws (one value, or one per env of the batch).

    Examples:
        >>> from torchrl.envs import GymWrapper, TransformedEnv
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv
        >>> env = TransformedEnv(
        ...     GymWrapper(CodeCorridorEnv(length=3), categorical_action_encoding=True),
        ...     StochasticActions(sticky_prob=1.0),
        ... )
        >>> td = env.reset()
        >>> td["action"] = torch.tensor(1)
        >>> _, td = env.step_and_maybe_reset(td)
        >>> td["action"] = torch.tensor(2)  # sticky_prob=1: action 1 is executed again
        >>> td = env.step(td)
        >>> env.transform._previous.item()
        1
    """

    def __init__(
        self,
        sticky_prob: float | Sequence[float] = 0.25,
        noise_std: float = 0.0,
        seed: int | Sequence[int] = 0,
    ) -> None:
        super().__init__(in_keys=[], out_keys=[])
        probs = list(sticky_prob) if isinstance(sticky_prob, Sequence) else [sticky_prob]
        if not probs or not all(0.0 <= p <= 1.0 for p in probs):
            raise ValueError(f"sticky_prob must be in [0, 1] (one per env), got {sticky_prob}")
        if noise_std < 0.0:
            raise ValueError(f"noise_std must be >= 0, got {noise_std}")
        self.sticky_prob, self.noise_std, self.seed = sticky_prob, noise_std, seed
        self._probs: list[float] = []
        self._rngs: list[np.random.Generator] = []
        self._has_previous = np.zeros(0, dtype=bool)
        self._previous: torch.Tensor | None = None

    def _setup(self, n: int) -> None:
        if len(self._rngs) == n:
            return
        self._probs = [float(p) for p in per_env(self.sticky_prob, n, "sticky_prob")]
        self._rngs = [np.random.default_rng(s) for s in per_env_seeds(self.seed, n)]
        self._has_previous = np.zeros(n, dtype=bool)

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        n = tensordict_reset.batch_size.numel()
        self._setup(n)
        self._has_previous[reset_rows(tensordict, n)] = False
        return tensordict_reset

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        n = tensordict.batch_size.numel()
        if len(self._rngs) != n:
            raise RuntimeError("StochasticActions: reset the env before stepping it")
        mask = tensordict.get("loss_mask", None)
        acts = np.ones(n, dtype=bool) if mask is None else mask.reshape(n, -1).all(-1).cpu().numpy()
        executed = action.clone().reshape(n, *action.shape[tensordict.batch_dims :])
        noisy = self.noise_std > 0 and action.is_floating_point()
        noised = []
        for i in np.flatnonzero(acts):
            rng = self._rngs[i]
            if self._has_previous[i] and rng.random() < self._probs[i]:
                executed[i] = self._previous.reshape(executed.shape)[i]
            elif noisy:
                noise = torch.from_numpy(rng.normal(0.0, self.noise_std, executed[i].shape))
                executed[i] = executed[i] + noise.to(action.dtype)
                noised.append(i)
        spec = self.parent.full_action_spec[self.parent.action_key] if noised else None
        if isinstance(spec, Bounded):
            low = spec.space.low.expand(action.shape).reshape(executed.shape)
            high = spec.space.high.expand(action.shape).reshape(executed.shape)
            executed[noised] = executed[noised].clamp(low[noised], high[noised])
        executed = executed.reshape(action.shape)
        if acts.any():
            tensordict = tensordict.clone(False)
            tensordict.set("action", executed)
        self._previous = executed.clone()
        self._has_previous[:] = True
        return tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict


class ExecutedAction(Transform):
    """Writes the action the env executed on the step that led to each state.

    Put it first in a ``Compose`` (its inverse then runs last, on the action the base env
    receives, after sticky actions and random exploration replaced the policy's). The entry
    of a reset state is 0 (no action led there); ``("next", out_key)`` of a collected step
    is the action executed from its root state, what a replay of the step repeats.

    Examples:
        >>> from torchrl.envs import GymWrapper, TransformedEnv
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv
        >>> env = TransformedEnv(
        ...     GymWrapper(CodeCorridorEnv(length=3), categorical_action_encoding=True),
        ...     ExecutedAction())
        >>> td = env.reset()
        >>> td["action"] = torch.tensor(2)
        >>> int(env.step(td)["next", "executed_action"])
        2
    """

    def __init__(self, action_key: str = "action", out_key: str = "executed_action") -> None:
        super().__init__(in_keys=[], out_keys=[out_key])
        self.action_key, self.out_key = action_key, out_key
        self._executed: torch.Tensor | None = None

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = self.parent.full_action_spec[self.action_key].clone()
        observation_spec[self.out_key] = spec
        return observation_spec

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        spec = self.parent.full_action_spec[self.action_key]
        tensordict_reset.set(self.out_key, spec.zero())
        return tensordict_reset

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._executed = tensordict.get(self.action_key).clone()
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        next_tensordict.set(self.out_key, self._executed)
        return next_tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict
