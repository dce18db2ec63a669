"""Exploration policies: random actions held for a geometric number of steps (SI 3.1).

Both are ``TensorDictModuleBase`` modules: they read the previous action from
``prev_action_key`` (absent at the start of a rollout) and write ``action_key`` and
``prev_action_key``, so the repetition state travels in the tensordict, not in the module.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

__all__ = ["RepeatedRandomContinuousPolicy", "RepeatedRandomDiscretePolicy"]


def _check_prob(repeat_prob: float) -> None:
    if not 0.0 <= repeat_prob < 1.0:
        raise ValueError(f"repeat_prob must be in [0, 1), got {repeat_prob}")


class RepeatedRandomDiscretePolicy(TensorDictModuleBase):
    """Uniform random discrete actions, each repeated with probability ``repeat_prob``.

    With ``repeat_prob=0.95`` an action is held for Geom(1/20) steps (mean 20).

    Args:
        num_actions: size of the discrete action space.
        repeat_prob: probability of repeating the previous action.
        batch_size: number of envs.
        generator: optional ``torch.Generator`` for reproducible draws.
        one_hot_dtype: write ``action_key`` one-hot, with this dtype (for a TorchRL
            ``OneHot`` action spec); ``None`` writes the index. ``prev_action_key`` always
            holds the index.

    Examples:
        >>> from tensordict import TensorDict
        >>> policy = RepeatedRandomDiscretePolicy(18, batch_size=4,
        ...     generator=torch.Generator().manual_seed(0))
        >>> td = policy(TensorDict({}, [4]))
        >>> td["action"].shape, td["action"].dtype
        (torch.Size([4]), torch.int64)
        >>> bool(((td["action"] >= 0) & (td["action"] < 18)).all())
        True
    """

    def __init__(
        self,
        num_actions: int,
        repeat_prob: float = 0.95,
        batch_size: int = 1,
        generator: torch.Generator | None = None,
        action_key: str = "action",
        prev_action_key: str = "prev_action",
        one_hot_dtype: torch.dtype | None = None,
    ) -> None:
        super().__init__()
        if num_actions < 1:
            raise ValueError(f"num_actions must be >= 1, got {num_actions}")
        _check_prob(repeat_prob)
        self.num_actions = num_actions
        self.one_hot_dtype = one_hot_dtype
        self.repeat_prob = repeat_prob
        self.batch_size = batch_size
        self.generator = generator
        self.action_key, self.prev_action_key = action_key, prev_action_key
        self.in_keys = [prev_action_key]
        self.out_keys = [action_key, prev_action_key]

    def draw_array(self, n: int, prev: np.ndarray | None) -> np.ndarray:
        """The next action indices ``int64 [n]`` of ``n`` envs whose previous ones are
        ``prev`` (``None`` at a rollout's start): :meth:`forward` on numpy, for the
        kernel's steps without tensordicts."""
        fresh = torch.randint(0, self.num_actions, (n,), generator=self.generator).numpy()
        if prev is None:
            return fresh
        # torch's rand is float32 and compares with the float32 nearest repeat_prob
        keep = torch.rand(n, generator=self.generator).numpy() < np.float32(self.repeat_prob)
        return np.where(keep, prev.reshape(n), fresh)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        n = tensordict.batch_size[0] if tensordict.batch_dims else 1
        prev = tensordict.get(self.prev_action_key, None)
        prev = None if prev is None else prev.detach().cpu().numpy().astype(np.int64)
        fresh = torch.from_numpy(self.draw_array(n, prev)).view(tensordict.batch_size)
        if self.one_hot_dtype is None:
            tensordict.set(self.action_key, fresh)
        else:
            one_hot = torch.nn.functional.one_hot(fresh, self.num_actions)
            tensordict.set(self.action_key, one_hot.to(self.one_hot_dtype))
        tensordict.set(self.prev_action_key, fresh)
        return tensordict


class RepeatedRandomContinuousPolicy(TensorDictModuleBase):
    """Continuous analogue: ``tanh(N(0, std^2))`` actions held with probability ``repeat_prob``.

    ``repeat_prob=0.9`` holds an action a mean of 10 steps (the Fetch setting). With
    ``bounds=(low, high)`` the ``tanh`` output is mapped from ``[-1, 1]`` onto them.

    Examples:
        >>> from tensordict import TensorDict
        >>> policy = RepeatedRandomContinuousPolicy(4, batch_size=2)
        >>> td = policy(TensorDict({}, [2]))
        >>> td["action"].shape, bool(td["action"].abs().max() <= 1)
        (torch.Size([2, 4]), True)
    """

    def __init__(
        self,
        action_dim: int,
        repeat_prob: float = 0.9,
        std: float = 2.0,
        batch_size: int = 1,
        generator: torch.Generator | None = None,
        action_key: str = "action",
        prev_action_key: str = "prev_action",
        bounds: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> None:
        super().__init__()
        if action_dim < 1:
            raise ValueError(f"action_dim must be >= 1, got {action_dim}")
        if std <= 0:
            raise ValueError(f"std must be > 0, got {std}")
        _check_prob(repeat_prob)
        self.action_dim, self.repeat_prob, self.std = action_dim, repeat_prob, std
        if bounds is not None:
            low, high = (torch.as_tensor(b, dtype=torch.float32).reshape(-1) for b in bounds)
            if low.shape != (action_dim,) or high.shape != (action_dim,) or (low > high).any():
                raise ValueError(
                    f"bounds must be (low, high) of {action_dim} values each with low <= high"
                )
            bounds = (low, high)
        self.bounds = bounds
        self.batch_size = batch_size
        self.generator = generator
        self.action_key, self.prev_action_key = action_key, prev_action_key
        self.in_keys = [prev_action_key]
        self.out_keys = [action_key, prev_action_key]

    def draw(self, n: int, prev: torch.Tensor | None) -> torch.Tensor:
        """The next actions ``[n, action_dim]`` of ``n`` envs whose previous ones are
        ``prev`` (``None`` at a rollout's start): :meth:`forward` without a tensordict."""
        noise = torch.randn(n, self.action_dim, generator=self.generator) * self.std
        fresh = torch.tanh(noise)
        if self.bounds is not None:
            low, high = self.bounds
            fresh = low + (fresh + 1) * 0.5 * (high - low)
        if prev is not None:
            keep = torch.rand(n, 1, generator=self.generator) < self.repeat_prob
            fresh = torch.where(keep, prev.view(n, self.action_dim), fresh)
        return fresh

    def draw_array(self, n: int, prev: np.ndarray | None) -> np.ndarray:
        """:meth:`draw` on numpy arrays."""
        return self.draw(n, None if prev is None else torch.from_numpy(prev)).numpy()

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        n = tensordict.batch_size[0] if tensordict.batch_dims else 1
        fresh = self.draw(n, tensordict.get(self.prev_action_key, None))
        fresh = fresh.view(*tensordict.batch_size, self.action_dim)
        tensordict.set(self.action_key, fresh)
        tensordict.set(self.prev_action_key, fresh)
        return tensordict
