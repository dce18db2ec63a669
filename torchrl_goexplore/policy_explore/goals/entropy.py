"""UPDATEENTROPY: the temperature that policy logits are divided by (Supplementary Algorithm 3).

``e = 1 + (scale * max(0, t - D)) ** power`` with ``scale = 0.01`` and ``power = 2``: the
policy samples as trained while the agent keeps the pace ``D`` it is expected to keep, and
more and more randomly the longer it lags, so that a stuck agent gets unstuck.

* returning: ``t`` is the number of actions since the last sub-goal and ``D`` the actions the
  stored trajectory spent between its last two reached entries
  (:attr:`~torchrl_goexplore.policy_explore.goals.trajectory.SoftTrajectoryTracker.previous_segment_actions`);
* exploring: ``t`` is the number of steps since the last new cell and ``D`` is
  :data:`EXPLORE_EXPECTED_STEPS` (50).
"""

from __future__ import annotations

import numpy as np

__all__ = ["EXPLORE_EXPECTED_STEPS", "entropy_temperature", "temperature"]

EXPLORE_EXPECTED_STEPS = 50
"""``D`` while exploring: steps without a new cell before the temperature rises."""


def entropy_temperature(
    steps: float | np.ndarray,
    expected: float | np.ndarray,
    *,
    scale: float = 0.01,
    power: float = 2.0,
) -> float | np.ndarray:
    """UPDATEENTROPY: ``1 + (scale * max(0, steps - expected)) ** power``.

    Args:
        steps: ``t``, actions since the last sub-goal (returning) or steps since the last
            new cell (exploring); ``>= 0``, a number or an array.
        expected: ``D``, the pace the agent is held to (``>= 0``), broadcast with ``steps``.
        scale: the factor of the lag (0.01 in the published runs).
        power: the exponent (2 in the published runs).

    Returns:
        The temperature ``e >= 1``: a float for numbers, an array otherwise.

    Raises:
        ValueError: negative ``steps``, ``expected`` or ``scale``, or ``power <= 0``.

    Examples:
        >>> entropy_temperature(30, 50), entropy_temperature(150, 50)
        (1.0, 2.0)
        >>> entropy_temperature(np.array([0, 60, 250]), EXPLORE_EXPECTED_STEPS).tolist()
        [1.0, 1.01, 5.0]
    """
    t = np.asarray(steps, dtype=np.float64)
    d = np.asarray(expected, dtype=np.float64)
    if (t < 0).any():
        raise ValueError(f"steps must be >= 0, got {steps}")
    if (d < 0).any():
        raise ValueError(f"expected must be >= 0, got {expected}")
    if scale < 0:
        raise ValueError(f"scale must be >= 0, got {scale}")
    if power <= 0:
        raise ValueError(f"power must be > 0, got {power}")
    e = 1.0 + (scale * np.maximum(0.0, t - d)) ** power
    return float(e) if e.ndim == 0 else e


def temperature(steps: int, expected: int) -> float:
    """:func:`entropy_temperature` of one env with the published ``scale`` and ``power``,
    in plain Python: the goal transform computes it for every env on every step, where
    numpy's checks and conversions would cost more than the formula.

    Examples:
        >>> temperature(150, 50) == entropy_temperature(150, 50)
        True
    """
    return 1.0 + (0.01 * max(0.0, float(steps - expected))) ** 2.0
