"""Environments: snapshot backends, the state-restoring transform, batched envs, factories,
and the generic TorchRL transforms the systems share (actions: :class:`StochasticActions`;
observations: :class:`DownsampleFrames`)."""

from torchrl_goexplore.envs.actions import ExecutedAction, StochasticActions
from torchrl_goexplore.envs.atari import AtariExploreEnvFactory, is_atari, make_atari
from torchrl_goexplore.envs.backends import (
    BatchedGymBackend,
    GymEnvBackend,
    RestoreBackend,
    TensorStateBackend,
    restore_backend_for,
)
from torchrl_goexplore.envs.batched import BatchedGymEnv
from torchrl_goexplore.envs.frames import DownsampleFrames
from torchrl_goexplore.envs.restore import StateRestoreTransform, find_restore_transform, reset_to
from torchrl_goexplore.envs.robotics import (
    FetchExploreEnvFactory,
    FetchSuccessWrapper,
    MujocoRefreshWrapper,
    is_robotics,
)
from torchrl_goexplore.envs.snapshot import (
    SnapshotBackend,
    SnapshotError,
    decode_snapshot,
    encode_snapshot,
)
from torchrl_goexplore.envs.snapshot_backends import (
    ALEBackend,
    MujocoBackend,
    ProtocolBackend,
    find_backend,
)
from torchrl_goexplore.envs.toy import CodeCorridorEnv

__all__ = [
    "ALEBackend",
    "AtariExploreEnvFactory",
    "BatchedGymBackend",
    "BatchedGymEnv",
    "CodeCorridorEnv",
    "DownsampleFrames",
    "ExecutedAction",
    "FetchExploreEnvFactory",
    "FetchSuccessWrapper",
    "GymEnvBackend",
    "MujocoRefreshWrapper",
    "MujocoBackend",
    "ProtocolBackend",
    "RestoreBackend",
    "SnapshotBackend",
    "SnapshotError",
    "StateRestoreTransform",
    "StochasticActions",
    "TensorStateBackend",
    "decode_snapshot",
    "encode_snapshot",
    "find_backend",
    "find_restore_transform",
    "is_atari",
    "is_robotics",
    "make_atari",
    "reset_to",
    "restore_backend_for",
]
