"""Videos of runs: an archive's trajectory, a demonstration, or a robustified policy.

``goexplore video RUN_DIR --out best.mp4`` replays the best trajectory of an exploration
run (``--cell ID`` another cell) from the archive's start snapshot and stored actions;
``goexplore video DEMOS_DIR --demo K`` replays demonstration ``K`` of a ``goexplore demos``
folder from its first snapshot; ``goexplore video --checkpoint ROB_DIR --episodes N`` plays
``N`` episodes of the robustified policy in the evaluation env. The extension picks the
format: ``.mp4`` (H.264), ``.webm`` (VP9) or ``.gif``. Atari frames are the emulator's
screen; MuJoCo frames (Fetch, the mazes) come from its offscreen renderer (EGL without a
display, or the backend that ``MUJOCO_GL`` names), through the task's camera. The score is
drawn over every frame.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from torchrl_goexplore.reporting.frames import FrameSource, overlay, write_video
from torchrl_goexplore.runs import read_json

if TYPE_CHECKING:
    from torchrl_goexplore.tasks import Task

__all__ = [
    "replay_frames",
    "start_snapshot",
    "video_of_archive",
    "video_of_checkpoint",
    "video_of_demo",
]


def _step(env: Any, action: Any) -> tuple[float, bool]:
    action = int(action) if np.ndim(action) == 0 else np.asarray(action)
    _, reward, terminated, truncated, _ = env.step(action)
    return float(reward), bool(terminated or truncated)


def replay_frames(
    env: Any,
    actions: np.ndarray,
    label: str = "",
    start: np.ndarray | bytes | None = None,
    camera: dict[str, Any] | None = None,
) -> Iterator[tuple[np.ndarray, float]]:
    """Replays ``actions`` in ``env`` from ``start`` (a snapshot; the reset state if None)
    and yields ``(frame with the score drawn, score)`` for the start and every step
    (MuJoCo frames seen through ``camera``, as :class:`FrameSource`)."""
    from torchrl_goexplore.envs.snapshot_backends import find_backend

    env.reset(seed=0)
    if start is not None and len(start) > 0:
        find_backend(env).load(env, start)
    source = FrameSource(env, camera=camera)
    try:
        score = 0.0
        yield overlay(source.frame(), f"{label} step 0  score {score:g}"), score
        for t, action in enumerate(actions, 1):
            reward, _ = _step(env, action)
            score += reward
            yield overlay(source.frame(), f"{label} step {t}  score {score:g}"), score
    finally:
        source.close()


def _task_of(config: dict[str, Any]) -> Task:
    from torchrl_goexplore.explore.run import run_task

    return run_task(config)


def _env_of(config: dict[str, Any], obs_type: str | None = None) -> Any:
    from torchrl_goexplore.explore.run import run_task

    return run_task(config).video_env(config, obs_type)


def start_snapshot(archive: Any) -> bytes | None:
    """The snapshot of the run's start: the entry with an empty trajectory (the start cell,
    not always row 0 once a representation change rebuilt the archive); None when no entry
    has one any more (the replay then starts from the env's reset state, the same state for
    these deterministic envs).

    Examples:
        >>> from torchrl_goexplore.archive import Archive
        >>> a = Archive()
        >>> _ = a.add_start(7, b"start")
        >>> start_snapshot(a)
        b'start'
    """
    rows = np.flatnonzero(archive.length == 0)
    return bytes(archive.snapshots[rows[0]]) if len(rows) else None


def best_trajectory(archive: Any) -> tuple[int, np.ndarray, float]:
    """``(cell, actions, score)`` of the best trajectory: that of
    ``archive.best_cell(include_done=True)``, or a finished episode that the archive kept
    (``record_finished_min_score``, the successes on Fetch; the shortest of the best) when
    it scores higher."""
    from torchrl_goexplore.cells.base import DONE_CELL

    key = archive.best_cell(include_done=True)
    actions, _ = archive.actions_and_rewards(key)
    score = float(archive.score[archive.row(key)])
    fin = archive.finished
    if len(fin["score"]) and fin["score"].max() > score:
        best = np.flatnonzero(fin["score"] == fin["score"].max())
        i = best[np.argmin(fin["length"][best])]
        actions, _ = archive.log.trajectory(int(fin["entry"][i]))
        key, score = DONE_CELL, float(fin["score"][i])
    return key, actions, score


def video_of_archive(
    run: str | Path, out: str | Path, cell: str = "BEST", fps: float | None = None
) -> dict[str, Any]:
    """Replays the trajectory of ``cell`` (``"BEST"`` or a cell id) of an exploration run
    into a video; returns what it wrote (``frames``, ``score``, the archive's ``expected``
    score of the cell)."""
    from torchrl_goexplore.archive import Archive
    from torchrl_goexplore.cells.base import DONE_CELL
    from torchrl_goexplore.explore.run import run_task

    run = Path(run)
    config = read_json(run / "collector.json", required=("config",))["config"]
    archive = Archive.load(run / "archive.npz", weights=run_task(config).selection(config))
    if len(archive) == 0:
        raise ValueError(f"{run}: the archive is empty")
    if str(cell).upper() == "BEST":
        key, actions, expected = best_trajectory(archive)
    else:
        try:
            key = int(cell)
        except ValueError:
            key = None
        if key is None or key not in archive:
            raise ValueError(f"--cell {cell}: no such cell in {run}/archive.npz (BEST or an id)")
        actions, _ = archive.actions_and_rewards(key)
        expected = float(archive.score[archive.row(key)])
    label = "best episode" if key == DONE_CELL else f"cell {key}"
    env = _env_of(config)
    task = _task_of(config)
    count, score = _write_replay(
        env, actions, label, start_snapshot(archive), out, fps or task.video_fps, task
    )
    return {
        "out": str(out),
        "frames": count,
        "cell": key,
        "score": score,
        "expected": expected,
        "steps": len(actions),
    }


def _write_replay(
    env: Any,
    actions: np.ndarray,
    label: str,
    start: np.ndarray | bytes | None,
    out: str | Path,
    fps: float,
    task: Task,
) -> tuple[int, float]:
    """Writes the replay of ``actions`` from ``start`` with ``task``'s camera; returns the
    frames and final score.

    The env is closed at the end.
    """
    scores: list[float] = []

    def frames() -> Iterator[np.ndarray]:
        for frame, score in replay_frames(env, actions, label, start, task.video_camera):
            scores.append(score)
            yield frame

    try:
        count = write_video(frames(), out, fps)
    finally:
        env.close()
    return count, scores[-1]


def video_of_demo(
    folder: str | Path, out: str | Path, demo: int = 0, fps: float | None = None
) -> dict[str, Any]:
    """Replays demonstration ``demo`` of a ``goexplore demos`` folder from its first
    snapshot and its actions into a video."""
    from torchrl_goexplore.data import DemoBuffer
    from torchrl_goexplore.data.demos import demo_snapshot

    folder = Path(folder)
    report = read_json(folder / "report.json")
    buffer = DemoBuffer.load(folder / "buffer")
    if not 0 <= demo < buffer.num_demos:
        raise ValueError(f"--demo must be in 0..{buffer.num_demos - 1}, got {demo}")
    td = buffer.demo(demo)
    config = report["exploration"]
    env = _env_of(config, report.get("obs_type"))
    _, start = demo_snapshot(td, 0)
    actions = td["action"].numpy()
    task = _task_of(config)
    label = f"demo {demo}"
    count, score = _write_replay(env, actions, label, start, out, fps or task.video_fps, task)
    return {
        "out": str(out),
        "frames": count,
        "demo": demo,
        "score": score,
        "expected": float(td["score"][-1]),
        "steps": len(actions),
    }


def video_of_checkpoint(
    checkpoint: str | Path,
    out: str | Path,
    episodes: int = 1,
    max_steps: int = 5000,
    seed: int = 12345,
    deterministic: bool = False,
    fps: float | None = None,
) -> dict[str, Any]:
    """Plays ``episodes`` episodes of a robustified policy (``checkpoint.pt`` or its folder)
    in the evaluation env (true start, the task's stochasticity) into one video."""
    import torch
    from torchrl.envs import ExplorationType, set_exploration_type
    from torchrl.envs.utils import step_mdp

    from torchrl_goexplore.learning.checkpoint import load_checkpoint
    from torchrl_goexplore.robustify import RobustifyConfig, RobustifyTask
    from torchrl_goexplore.robustify.single_env import make_eval_env

    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    path = Path(checkpoint)
    file = path / "checkpoint.pt" if path.is_dir() else path
    if not file.exists():
        raise ValueError(f"--checkpoint {checkpoint}: no checkpoint.pt")
    state = load_checkpoint(file)  # checked: its manifest, its records' CRCs, its entries
    task = RobustifyTask(**state["task"])
    config = RobustifyConfig.from_dict(state["config"])
    actor, _, _ = task.make_networks()
    actor.load_state_dict(state["actor"])
    env = make_eval_env(task, config, seed)
    gym_env = env.base_env._env
    source = FrameSource(gym_env, camera=task.spec.video_camera)
    scores: list[float] = []
    mode = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM

    def frames() -> Iterator[np.ndarray]:
        for episode in range(episodes):
            td = env.reset()
            score = 0.0
            label = f"episode {episode + 1}/{episodes}"
            yield overlay(source.frame(), f"{label} step 0  score 0")
            for t in range(1, max_steps + 1):
                with set_exploration_type(mode), torch.no_grad():
                    td = actor(td)
                td = env.step(td)
                score += float(td["next", "reward"].sum())
                yield overlay(source.frame(), f"{label} step {t}  score {score:g}")
                if bool(td["next", "done"].any()):
                    break
                td = step_mdp(td)
            scores.append(score)

    try:
        count = write_video(frames(), out, fps or task.spec.video_fps)
    finally:
        source.close()
        env.close()
    return {"out": str(out), "frames": count, "scores": scores, "checkpoint": str(file)}


def run_kind(folder: str | Path) -> str:
    """``"exploration"``, ``"demos"`` or ``"robustify"``: what kind of run a folder holds.

    Raises:
        ValueError: none of them.
    """
    from torchrl_goexplore.runs.folder import read_owner

    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: no such folder (give a run folder)")
    owner = read_owner(folder)
    if owner is not None and owner["command"] == "policy-explore":
        raise ValueError(
            f"{folder}: a `goexplore policy-explore` run; videos play exploration runs, "
            "demonstrations and robustify checkpoints"
        )
    if (folder / "collector.json").exists():
        return "exploration"
    if (folder / "buffer").exists() and (folder / "report.json").exists():
        return "demos"
    if (folder / "checkpoint.pt").exists():
        return "robustify"
    raise ValueError(
        f"{folder}: not a run folder (no collector.json, buffer/ + report.json or checkpoint.pt)"
    )
