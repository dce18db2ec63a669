"""Demonstrations: archive trajectories replayed into TensorDicts, and RESTOREDEMO.

A demonstration is rebuilt by replaying the archive's actions from the start in a fresh env,
so what is stored is what the env really produces. Each step ``i`` holds the observation
``s_i`` (every observation key of the env), the action ``a_i``, the reward ``r_i``, ``done``,
the score after the step, the discounted return ``R_i = sum_k gamma^k r_{i+k}`` (the ``R``
of the SIL loss) and a slice ``sim_chunk`` of a simulator snapshot: the snapshot of
``s_j``, for every ``j`` multiple of ``snapshot_every`` (``N``) with ``j + N <= T``, is cut into
``N`` chunks stored in steps ``j .. j + N - 1``. A snapshot every ``N`` steps thus costs
``snapshot_size / N`` bytes per step, in the same storage as everything else.

:func:`restore_demo` is ``RESTOREDEMO(demo, i)`` of Supplementary Algorithm 2: restore the
nearest snapshot at or before ``i`` and replay the demonstration's actions up to ``i``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict

from torchrl_goexplore.data.extract import ArchiveTrajectory
from torchrl_goexplore.envs.backends import step_actions
from torchrl_goexplore.envs.snapshot_backends import find_backend

__all__ = [
    "DemoReplayError",
    "StartSnapshots",
    "demo_snapshot",
    "discounted_returns",
    "replay_demonstration",
    "restore_demo",
]


class DemoReplayError(RuntimeError):
    """A trajectory that does not reproduce the archive's score when replayed."""


def discounted_returns(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """``R_t = r_t + gamma * R_{t+1}`` for every step.

    Examples:
        >>> discounted_returns(np.array([0.0, 0.0, 1.0]), 0.5).tolist()
        [0.25, 0.5, 1.0]
    """
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    out = np.zeros(len(rewards), dtype=np.float64)
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = float(rewards[t]) + gamma * acc
        out[t] = acc
    return out


def _obs_dict(obs: Any) -> dict[str, np.ndarray]:
    if isinstance(obs, dict):
        return {k: np.asarray(v) for k, v in obs.items()}
    return {"observation": np.asarray(obs)}


def replay_demonstration(
    env_fn: Callable[[], Any],
    trajectory: ArchiveTrajectory,
    *,
    gamma: float = 0.999,
    snapshot_every: int = 100,
    snapshot_size: int | None = None,
    seed: int = 0,
    tolerance: float = 1e-6,
    until_score: float | None = None,
) -> TensorDict:
    """Replays ``trajectory`` in ``env_fn()`` and records it as a ``TensorDict[T]``.

    Args:
        env_fn: factory of the env the demonstration is for (deterministic, same dynamics
            as the exploration env; its observation type is what the demo stores).
        trajectory: the actions and expected score (from :mod:`~torchrl_goexplore.data.extract`).
        gamma: discount of the stored returns.
        snapshot_every: keep a simulator snapshot every this many steps.
        snapshot_size: fixed snapshot size (default: the backend's).
        seed: reset seed (must match the exploration run's start).
        tolerance: allowed difference between the replayed and the archive's score.
        until_score: cut the demonstration at the first step whose score reaches this.

    Raises:
        DemoReplayError: the replay does not reproduce the archive's score (or episode end).
    """
    if snapshot_every < 1:
        raise ValueError(f"snapshot_every must be >= 1, got {snapshot_every}")
    if len(trajectory) < snapshot_every:
        raise ValueError(
            f"the trajectory has {len(trajectory)} steps, fewer than snapshot_every="
            f"{snapshot_every}: lower snapshot_every"
        )
    env = env_fn()
    backend = find_backend(env)
    size = snapshot_size or _default_snapshot_size(env, backend)
    obs, _ = env.reset(seed=seed)
    observations: dict[str, list[np.ndarray]] = {k: [] for k in _obs_dict(obs)}
    snaps, rewards, dones = [], [], []
    score = 0.0
    actions = trajectory.actions
    for i, action in enumerate(actions):
        for k, v in _obs_dict(obs).items():
            observations[k].append(v.copy())
        snaps.append(backend.snapshot(env, size) if i % snapshot_every == 0 else None)
        obs, reward, terminated, truncated, _ = env.step(
            int(action) if np.ndim(action) == 0 else action
        )
        rewards.append(float(reward))
        dones.append(bool(terminated or truncated))
        score += float(reward)
        if until_score is not None and score >= until_score:
            break
        if dones[-1] and i != len(actions) - 1:
            raise DemoReplayError(f"replay ended at step {i} of {len(actions)}")
    env.close()
    n = len(rewards)
    if until_score is None and abs(score - trajectory.score) > tolerance:
        raise DemoReplayError(
            f"replayed score {score} differs from the archive's {trajectory.score}: "
            "is the env the same (frame skip, sticky actions off, end on life loss) as "
            "the exploration's?"
        )
    if until_score is not None and score < until_score:
        raise DemoReplayError(f"the trajectory never reaches score {until_score} (got {score})")
    if n < snapshot_every:
        raise DemoReplayError(
            f"cut at {n} steps, fewer than snapshot_every={snapshot_every}: lower snapshot_every"
        )
    rew = np.asarray(rewards, dtype=np.float32)
    sim = _chunk_snapshots(snaps, n, snapshot_every, size)
    data = {k: torch.from_numpy(np.stack(v[:n])) for k, v in observations.items()}
    act = np.asarray(actions[:n])
    data.update(
        action=torch.from_numpy(act.copy()),
        reward=torch.from_numpy(rew).unsqueeze(-1),
        done=torch.from_numpy(np.asarray(dones)).unsqueeze(-1),
        score=torch.from_numpy(np.cumsum(rew, dtype=np.float64)).unsqueeze(-1),
        returns=torch.from_numpy(discounted_returns(rew, gamma)).unsqueeze(-1),
        step=torch.arange(n),
        sim_chunk=torch.from_numpy(sim),
        snapshot_every=torch.full((n,), snapshot_every, dtype=torch.int32),
    )
    return TensorDict(data, batch_size=[n])


def _chunk_snapshots(snaps: list, n: int, every: int, size: int) -> np.ndarray:
    width = -(-size // every)
    out = np.zeros((n, width), dtype=np.uint8)
    for j in range(0, n - every + 1, every):
        padded = np.zeros(width * every, dtype=np.uint8)
        padded[:size] = snaps[j]
        out[j : j + every] = padded.reshape(every, width)
    return out


def demo_snapshot(demo: TensorDict, i: int) -> tuple[int, np.ndarray]:
    """The demonstration's stored snapshot nearest at or before step ``i``.

    Returns:
        ``(j, snapshot)``: its step and its bytes (a snapshot array, zero-padded).

    Raises:
        IndexError: ``i`` outside the demonstration.
    """
    n = demo.batch_size[0]
    if not 0 <= i < n:
        raise IndexError(f"step {i} outside the demonstration (0..{n - 1})")
    chunks = demo["sim_chunk"]
    n = chunks.shape[0]
    every = int(demo["snapshot_every"][0])
    j = min(i // every * every, (n // every - 1) * every)
    return j, chunks[j : j + every].reshape(-1).numpy()


def _default_snapshot_size(env: Any, backend: Any) -> int:
    if backend.name == "mujoco":
        return 8192
    pixels = getattr(env.unwrapped, "_obs_type", "ram") in ("rgb", "grayscale")
    return 65536 if pixels else 16384


def restore_demo(env: Any, demo: TensorDict, i: int) -> Any:
    """RESTOREDEMO(demo, i): brings the gymnasium ``env`` to the state of step ``i``.

    Restores the nearest snapshot at or before ``i``, then replays the demonstration's
    actions up to ``i``. Returns the env's observation of step ``i``.

    Raises:
        IndexError: ``i`` outside the demonstration.
    """
    backend = find_backend(env)
    j, snap = demo_snapshot(demo, i)
    obs = backend.load(env, snap)
    replayed = step_actions(env, demo["action"][j:i].numpy())
    return obs if replayed is None else replayed


class StartSnapshots:
    """RESTOREDEMO with a memory: the state of every demonstration step restored once is
    kept, so a later start at that step is one restore, with no actions replayed.

    :func:`restore_demo` restores the stored snapshot at or before a step and replays the
    demonstration's actions from there (up to ``snapshot_every - 1`` of them: about 8% more
    simulator steps than the training steps on Fetch, whose short episodes restart often).
    The backward curriculum draws its starts around one point per demonstration, so the
    same few steps come back again and again. The kept state is the simulator's snapshot
    after that replay (its time-limit counter included), so the env continues exactly as
    after :func:`restore_demo`.

    Args:
        demos: the demonstrations (``restore`` takes an index into them).
        max_entries: states kept at most (later steps are restored by replay again).

    Examples:
        >>> import numpy as np
        >>> from torchrl_goexplore.data.extract import ArchiveTrajectory
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv
        >>> make = lambda: CodeCorridorEnv(length=5)
        >>> demo = replay_demonstration(
        ...     make, ArchiveTrajectory(make().code.copy(), np.array([0, 0, 0, 0, 1.0]), 1.0),
        ...     snapshot_every=4)
        >>> starts, env = StartSnapshots([demo]), make()
        >>> first = starts.restore(env, 0, 3)  # the snapshot of step 0, then 3 actions
        >>> again = starts.restore(env, 0, 3)  # one restore
        >>> bool(np.array_equal(first, again)), len(starts)
        (True, 1)
    """

    def __init__(self, demos: list[TensorDict], max_entries: int = 4096) -> None:
        if max_entries < 0:
            raise ValueError(f"max_entries must be >= 0, got {max_entries}")
        self.demos = demos
        self.max_entries = max_entries
        self.hits = 0  # restores served from memory
        self._states: dict[tuple[int, int], bytes] = {}

    def __len__(self) -> int:
        return len(self._states)

    def restore(self, env: Any, demo: int, i: int) -> Any:
        """Brings ``env`` to step ``i`` of demonstration ``demo``; returns its observation.

        Raises:
            IndexError: ``i`` outside the demonstration.
        """
        backend = find_backend(env)
        state = self._states.get((demo, i))
        if state is not None:
            self.hits += 1
            return backend.restore(env, state)
        obs = restore_demo(env, self.demos[demo], i)
        replayed = demo_snapshot(self.demos[demo], i)[0] != i  # else one restore already
        if replayed and len(self._states) < self.max_entries:
            self._states[(demo, i)] = backend.clone(env)
        return obs
