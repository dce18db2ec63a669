"""Observation transforms shared by the systems: Atari frames to the networks' input size.

TorchRL's ``Resize`` needs torchvision (not a dependency here) and interpolates;
:class:`DownsampleFrames` keeps every other pixel, as the paper's 105 x 80 frames do.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import (
    Transform,
)

__all__ = ["DownsampleFrames"]


class DownsampleFrames(Transform):
    """``[..., 210, 160, 3]`` uint8 RGB frames to ``[..., 3, 105, 80]`` (every other pixel),
    or to one grey channel ``[..., 1, 105, 80]`` with ``grey=True``.

    Examples:
        >>> t = DownsampleFrames()
        >>> t._apply_transform(torch.zeros(2, 210, 160, 3, dtype=torch.uint8)).shape
        torch.Size([2, 3, 105, 80])
    """

    def __init__(self, in_key: str = "pixels", out_key: str = "pixels", grey: bool = False) -> None:
        super().__init__(in_keys=[in_key], out_keys=[out_key])
        self.grey = grey

    def _apply_transform(self, obs: torch.Tensor) -> torch.Tensor:
        half = obs[..., ::2, ::2, :]
        if not self.grey:
            return half.movedim(-1, -3).contiguous()
        if half.device.type == "cpu":
            # numpy's strided integer arithmetic is 3-5 times faster here than torch's
            # (its integer division above all), and this runs at every env step
            return torch.from_numpy(_grey_numpy(half.numpy())).unsqueeze(-3)
        return _grey_torch(half).unsqueeze(-3)

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Any) -> Any:
        spec = observation_spec[self.in_keys[0]]
        channels = 1 if self.grey else spec.shape[-1]
        shape = (*spec.shape[:-3], channels, spec.shape[-3] // 2, spec.shape[-2] // 2)
        from torchrl.data import Bounded

        observation_spec[self.out_keys[0]] = Bounded(
            0, 255, shape=shape, dtype=torch.uint8, device=spec.device
        )
        return observation_spec


def _grey_numpy(rgb: np.ndarray) -> np.ndarray:
    """``round((r + g + b) / 3)`` of ``[..., 3]`` uint8 pixels, in integers: ``s / 3`` is
    never half an integer, so ``(2 s + 3) // 6`` is the rounded float mean exactly."""
    total = rgb[..., 0].astype(np.uint16)
    total += rgb[..., 1]
    total += rgb[..., 2]
    total *= 2
    total += 3
    total //= 6
    return total.astype(np.uint8)


def _grey_torch(rgb: torch.Tensor) -> torch.Tensor:
    """:func:`_grey_numpy` in torch, for frames on another device."""
    total = rgb.sum(-1, dtype=torch.int16)
    return torch.div(2 * total + 3, 6, rounding_mode="floor").to(torch.uint8)
