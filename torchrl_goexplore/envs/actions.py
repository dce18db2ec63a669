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

__all__ = ["ActionPerturbation", "ExecutedAction", "StochasticActions"]


class ActionPerturbation:
    """Sticky actions and actuator noise of one env, on numpy actions (SI 10 and 13).

    On a policy step, with probability ``sticky_prob`` the action executed last is repeated;
    otherwise a floating-point action gets ``N(0, noise_std^2)`` noise, clipped to
    ``bounds``. Other steps (demonstration replays) execute the action as given. Either way
    the executed action becomes the one a later sticky step repeats.
    :class:`StochasticActions` runs one per env of its batch, and so does the batched
    robustification env.

    Args:
        sticky_prob: probability of repeating the previous executed action.
        noise_std: standard deviation of the Gaussian noise (floating-point actions).
        seed: seed of the draws.
        bounds: ``(low, high)`` arrays the noisy action is clipped to, or ``None``.

    Examples:
        >>> perturb = ActionPerturbation(sticky_prob=1.0)
        >>> perturb(np.array(1), policy_step=True).item()  # nothing to repeat yet
        1
        >>> perturb(np.array(2), policy_step=True).item()
        1
    """

    def __init__(
        self,
        sticky_prob: float = 0.25,
        noise_std: float = 0.0,
        seed: int = 0,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        if not 0.0 <= sticky_prob <= 1.0:
            raise ValueError(f"sticky_prob must be in [0, 1], got {sticky_prob}")
        if noise_std < 0.0:
            raise ValueError(f"noise_std must be >= 0, got {noise_std}")
        self.sticky_prob, self.noise_std, self.bounds = sticky_prob, noise_std, bounds
        self.rng = np.random.default_rng(seed)
        self.previous: np.ndarray | None = None

    def reset(self) -> None:
        """A new episode: nothing to repeat."""
        self.previous = None

    def __call__(self, action: np.ndarray, policy_step: bool) -> np.ndarray:
        """The action the env executes (a new array)."""
        if policy_step:
            if self.previous is not None and self.rng.random() < self.sticky_prob:
                action = self.previous
            elif self.noise_std > 0 and np.issubdtype(action.dtype, np.floating):
                noise = self.rng.normal(0.0, self.noise_std, action.shape)
                action = action + noise.astype(action.dtype)
                if self.bounds is not None:
                    action = np.clip(action, *self.bounds)
        self.previous = np.array(action)
        return self.previous


class StochasticActions(Transform):
    """Sticky actions and Gaussian actuator noise on policy steps only (SI 10 and 13).

    With probability ``sticky_prob`` the env repeats the action it executed last instead of
    the new one; continuous actions also get ``N(0, noise_std^2)`` noise, clipped to the
    action bounds. Steps whose root ``loss_mask`` is ``False`` (demonstration replays) are
    executed as given, since replayed transitions cannot be stochastic (Algorithm 2, line 29).
    The collected ``action`` stays the policy's; only the executed one changes.

    Put it *before* :class:`BackwardStartTransform` in a ``Compose``: inverse transforms
    run last-to-first, so it then sees the action the demonstration replay chose.

    On an env of batch size ``[B]`` each env keeps its own :class:`ActionPerturbation`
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
        >>> env.transform.perturbations[0].previous.item()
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
        self.perturbations: list[ActionPerturbation] = []

    def _setup(self, n: int) -> None:
        if len(self.perturbations) == n:
            return
        probs = per_env(self.sticky_prob, n, "sticky_prob")
        seeds = per_env_seeds(self.seed, n)
        bounds = self._bounds(n) if self.noise_std > 0 else [None] * n
        self.perturbations = [
            ActionPerturbation(float(p), self.noise_std, s, b)
            for p, s, b in zip(probs, seeds, bounds, strict=True)
        ]

    def _bounds(self, n: int) -> list[tuple[np.ndarray, np.ndarray] | None]:
        """Per env, the bounds of a bounded action spec (``None`` for unbounded ones)."""
        spec = self.parent.full_action_spec[self.parent.action_key]
        if not isinstance(spec, Bounded):
            return [None] * n
        event_shape = spec.shape[len(self.parent.batch_size) :]
        low = spec.space.low.expand(spec.shape).reshape(n, *event_shape).cpu().numpy()
        high = spec.space.high.expand(spec.shape).reshape(n, *event_shape).cpu().numpy()
        return [(low[i], high[i]) for i in range(n)]

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        n = tensordict_reset.batch_size.numel()
        self._setup(n)
        for i in reset_rows(tensordict, n):
            self.perturbations[i].reset()
        return tensordict_reset

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        n = tensordict.batch_size.numel()
        if len(self.perturbations) != n:
            raise RuntimeError("StochasticActions: reset the env before stepping it")
        mask = tensordict.get("loss_mask", None)
        acts = np.ones(n, dtype=bool) if mask is None else mask.reshape(n, -1).all(-1).cpu().numpy()
        event_shape = action.shape[tensordict.batch_dims :]
        rows = action.detach().reshape(n, *event_shape).cpu().numpy()
        executed = [p(rows[i], bool(acts[i])) for i, p in enumerate(self.perturbations)]
        if acts.any():
            # the input is already the shallow copy that TorchRL's inv makes
            out = torch.from_numpy(np.stack(executed)).reshape(action.shape)
            tensordict.set("action", out.to(action.device))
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
