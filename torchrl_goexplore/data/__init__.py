"""Demonstrations from exploration archives."""

from torchrl_goexplore.data.buffer import (
    DemoBuffer,
    demo_ranges,
    reward_multiplier,
    reward_scaling_transform,
)
from torchrl_goexplore.data.demos import (
    DemoReplayError,
    StartSnapshots,
    discounted_returns,
    replay_demonstration,
    restore_demo,
)
from torchrl_goexplore.data.extract import (
    ArchiveTrajectory,
    action_difference,
    extract_atari_demo,
    extract_robotics_demos,
)

__all__ = [
    "ArchiveTrajectory",
    "DemoBuffer",
    "demo_ranges",
    "reward_multiplier",
    "reward_scaling_transform",
    "DemoReplayError",
    "StartSnapshots",
    "action_difference",
    "discounted_returns",
    "extract_atari_demo",
    "extract_robotics_demos",
    "replay_demonstration",
    "restore_demo",
]
