"""Pictures of runs: exploration progress and rooms; robustification curriculum and scores."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import EngFormatter  # noqa: E402

from torchrl_goexplore.archive import Archive  # noqa: E402
from torchrl_goexplore.cells.base import DONE_CELL  # noqa: E402
from torchrl_goexplore.envs.snapshot import decode_snapshot  # noqa: E402

__all__ = [
    "plot_cell_grids",
    "plot_compared_runs",
    "plot_policy_explore",
    "plot_progress",
    "plot_robustify",
    "plot_rooms",
    "room_screens",
]

# Level 1 of Montezuma's Revenge is a pyramid of 24 rooms: (row, column) of each room.
_MONTEZUMA_LAYOUT = {
    **{r: (0, 3 + r) for r in range(0, 3)},
    **{r: (1, 2 + r - 3) for r in range(3, 8)},
    **{r: (2, 1 + r - 8) for r in range(8, 15)},
    **{r: (3, r - 15) for r in range(15, 24)},
}


def _frames_axis(ax: Any) -> None:
    """``frames`` on the x axis, with 200k / 1M style ticks that do not run together."""
    ax.set_xlabel("frames")
    ax.xaxis.set_major_formatter(EngFormatter(sep=""))


def _history_panels(
    history: list[dict[str, Any]], frames: np.ndarray, panels: list[tuple[str, str]]
) -> tuple[Any, np.ndarray]:
    """One panel per ``(key, title)`` of the history against frames (``None``: gaps)."""
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.2))
    axes = np.atleast_1d(axes)
    for ax, (key, label) in zip(axes, panels):
        values = [np.nan if h.get(key) is None else h[key] for h in history]
        ax.plot(frames, values)
        _frames_axis(ax)
        ax.set_title(label)
        ax.grid(alpha=0.3)
    return fig, axes


def plot_progress(history: list[dict[str, Any]], path: str | Path) -> None:
    """Cells, rooms (when known) and best score against frames, one panel each."""
    frames = np.array([h["frames"] for h in history], dtype=np.float64)
    panels = [("cells", "cells"), ("max_cell_score", "best cell score")]
    if history and history[-1].get("rooms") is not None:
        panels.insert(1, ("rooms", "rooms"))
    if history and history[-1].get("max_score") is not None:
        panels.append(("max_score", "best end-of-episode score"))
    fig, _ = _history_panels(history, frames, panels)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def held_values(history: list[dict[str, Any]], key: str, frames: np.ndarray) -> np.ndarray:
    """``key`` of the history at each of ``frames``: the value of the last record at or
    before it (a run's best score or cell count holds until the next record); ``nan``
    before the first record, past the last one and where the record has no value.

    Examples:
        >>> history = [{"frames": 10, "cells": 3}, {"frames": 20, "cells": 5}]
        >>> held_values(history, "cells", np.array([5, 10, 15, 20, 25])).tolist()
        [nan, 3.0, 3.0, 5.0, nan]
    """
    at = np.array([h["frames"] for h in history], dtype=np.float64)
    values = np.array(
        [np.nan if h.get(key) is None else float(h[key]) for h in history], dtype=np.float64
    )
    index = np.searchsorted(at, frames, side="right") - 1
    out = np.where(index >= 0, values[np.clip(index, 0, None)], np.nan)
    return np.where(frames > at[-1], np.nan, out)


def plot_compared_runs(
    histories: dict[str, list[dict[str, Any]]], path: str | Path, points: int = 400
) -> None:
    """Runs of one setting (seeds, say) on one picture: each run's curve, and the median and
    the range over the runs, of cells, rooms (when known), the best end-of-episode score
    and, for policy-based runs, the return success against frames. Where a run has ended,
    the median and range are over the runs still going.

    Raises:
        ValueError: no history, or one without records.
    """
    if not histories or any(not h for h in histories.values()):
        raise ValueError("plot_compared_runs needs at least one history, none of them empty")
    last = max(h[-1]["frames"] for h in histories.values())
    frames = np.linspace(0.0, float(last), points)
    panels = [
        ("cells", "cells"),
        ("rooms", "rooms"),
        ("max_score", "best end-of-episode score"),
        ("return_success", "return success (last attempts)"),
    ]
    panels = [p for p in panels if any(h[-1].get(p[0]) is not None for h in histories.values())]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.4 * len(panels), 3.4))
    for ax, (key, title) in zip(np.atleast_1d(axes), panels):
        curves = np.stack([held_values(h, key, frames) for h in histories.values()])
        going = ~np.isnan(curves).all(0)
        with np.errstate(all="ignore"):
            low, mid, high = (np.nanpercentile(curves[:, going], q, axis=0) for q in (0, 50, 100))
        ax.fill_between(frames[going], low, high, alpha=0.2, color="C0", label="range")
        ax.plot(frames[going], mid, color="C0", lw=2, label="median")
        for i, (label, curve) in enumerate(zip(histories, curves)):
            ax.plot(frames, curve, lw=0.8, color=f"C{i + 1}", label=label)
        _frames_axis(ax)
        ax.set_title(title)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def room_screens(
    archive: Archive, env_id: str, fields: dict[str, np.ndarray] | None = None
) -> dict[tuple[int, int], np.ndarray]:
    """One RGB screen per (level, room): the highest-scoring cell of the room, restored.

    ALE does not restore the screen with the state, so one NOOP frame is emulated after the
    restore to draw it. ``fields``: each row's ``room`` (and ``level``) where the archive's
    own cells do not decode to rooms (see :func:`~torchrl_goexplore.tasks.atari.domain_fields`).
    """
    import ale_py

    from torchrl_goexplore.envs.atari import make_atari

    fields = archive.fields() if fields is None else fields
    if "room" not in fields:
        raise ValueError("room pictures need cells that know rooms (montezuma or pitfall)")
    env = make_atari(env_id, obs_type="rgb", frameskip=1)
    env.reset(seed=0)
    ale = env.unwrapped.ale
    levels = fields.get("level", np.zeros(len(archive), dtype=np.int64))
    valid = archive.cells != DONE_CELL
    screens = {}
    for level, room in sorted(set(zip(levels[valid].tolist(), fields["room"][valid].tolist()))):
        rows = np.flatnonzero(valid & (levels == level) & (fields["room"] == room))
        best = rows[np.argmax(archive.score[rows])]
        payload = decode_snapshot(archive.snapshots[best])
        (n,) = struct.unpack_from("<I", payload)
        ale.restoreState(ale_py.ALEState(payload[4 : 4 + n]))
        ale.act(0)
        screens[(level, room)] = ale.getScreenRGB().copy()
    env.close()
    return screens


def plot_rooms(
    archive: Archive,
    env_id: str,
    path: str | Path,
    montezuma: bool,
    fields: dict[str, np.ndarray] | None = None,
) -> int:
    """Draws the rooms found (Montezuma's pyramid layout per level, else a grid);
    ``fields`` as in :func:`room_screens`.

    Returns:
        the number of (level, room) pairs drawn.
    """
    screens = room_screens(archive, env_id, fields)
    keys = sorted(screens)
    if montezuma:
        levels = sorted({lv for lv, _ in keys})
        fig, axes = plt.subplots(
            4 * len(levels), 9, figsize=(9 * 1.6, 4 * len(levels) * 2.1), squeeze=False
        )
        for ax in axes.ravel():
            ax.axis("off")
        for level, room in keys:
            r, c = _MONTEZUMA_LAYOUT.get(room, (3, room % 9))
            ax = axes[4 * levels.index(level) + r, c]
            ax.imshow(screens[(level, room)])
            ax.set_title(f"L{level + 1} room {room}", fontsize=7)
    else:
        cols = min(8, max(1, len(keys)))
        rows = int(np.ceil(len(keys) / cols))
        fig, axes = plt.subplots(rows, cols, figsize=(cols * 1.6, rows * 2.1), squeeze=False)
        for ax in axes.ravel():
            ax.axis("off")
        for ax, key in zip(axes.ravel(), keys):
            ax.imshow(screens[key])
            ax.set_title(f"room {key[1]}", fontsize=7)
    fig.suptitle(f"{len(keys)} rooms found")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return len(keys)


def plot_robustify(
    history: list[dict[str, Any]],
    evaluations: list[dict[str, Any]],
    folder: str | Path,
    demo_lengths: list[int],
) -> None:
    """``curriculum.png`` (start point per demo against frames) and ``evaluation.png``
    (evaluation score, and success rate where known, against frames)."""
    folder = Path(folder)
    if history:
        frames = np.array([h["frames"] for h in history], dtype=np.float64)
        fig, ax = plt.subplots(figsize=(5.5, 3.4))
        for d, n in enumerate(demo_lengths[:10]):
            starts = [h.get(f"start_{d}", np.nan) for h in history]
            ax.plot(frames, starts, label=f"demo {d} (length {n})")
        _frames_axis(ax)
        ax.set_ylabel("start point (demo step)")
        ax.set_ylim(bottom=0)
        ax.set_title("backward curriculum")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(folder / "curriculum.png", dpi=100)
        plt.close(fig)
    if evaluations:
        frames = np.array([e["frames"] for e in evaluations], dtype=np.float64)
        has_success = "success_rate" in evaluations[-1]
        fig, axes = plt.subplots(1, 2 if has_success else 1, figsize=(5 * (1 + has_success), 3.4))
        axes = np.atleast_1d(axes)
        mean = np.array([e["mean_score"] for e in evaluations])
        lo = np.array([e["ci95"][0] for e in evaluations])
        hi = np.array([e["ci95"][1] for e in evaluations])
        axes[0].plot(frames, mean, marker="o")
        axes[0].fill_between(frames, lo, hi, alpha=0.3)
        _frames_axis(axes[0])
        axes[0].set_ylabel("mean score (95% CI)")
        if has_success:
            axes[1].plot(frames, [e["success_rate"] for e in evaluations], marker="o")
            _frames_axis(axes[1])
            axes[1].set_ylabel("success rate")
            axes[1].set_ylim(0, 1.05)
        fig.suptitle("evaluation from the true start, stochastic env")
        fig.tight_layout()
        fig.savefig(folder / "evaluation.png", dpi=100)
        plt.close(fig)


def plot_policy_explore(history: list[dict[str, Any]], path: str | Path) -> None:
    """Policy-based Go-Explore: cells, rooms (when known), best score and return success
    against frames, one panel each (``None`` values are gaps)."""
    frames = np.array([h["frames"] for h in history], dtype=np.float64)
    panels = [
        ("cells", "cells"),
        ("max_score", "best score from the start"),
        ("return_success", "return success (last attempts)"),
    ]
    if history and history[-1].get("rooms") is not None:
        panels.insert(1, ("rooms", "rooms"))
    fig, axes = _history_panels(history, frames, panels)
    axes[-1].set_ylim(0, 1.05)  # the return success, a fraction
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_cell_grids(
    cells: np.ndarray,
    fields: dict[str, np.ndarray],
    actions: np.ndarray,
    path: str | Path,
    *,
    goal: int | None = None,
    x_field: str = "x",
    y_field: str = "y",
    max_panels: int = 24,
) -> int:
    """Draws an archive of domain cells as position grids, one panel per value of the other
    fields (level, room, keys held), each cell a square coloured by the actions taken in it
    (the count that sets its selection weight), on a log scale.

    Args:
        cells: the cell keys (:data:`~torchrl_goexplore.cells.DONE_CELL` is left out).
        fields: the decoded fields of ``cells`` (``PackedCells.decode``), one array each.
        actions: the actions taken in each cell.
        path: the image file.
        goal: a cell to outline in red (the test's goal, ``best_cell``).
        x_field, y_field: the position fields; y grows upwards, as in the RAM.
        max_panels: draw at most this many panels, those with the most cells.

    Returns:
        the number of panels drawn (0, and no file, when only the done cell is given).

    Raises:
        KeyError: ``x_field`` or ``y_field`` not among ``fields``.

    Examples:
        >>> import tempfile
        >>> from torchrl_goexplore.tasks.pitfall import PitfallCells
        >>> cells = PitfallCells(lives=False)
        >>> keys = cells.encode({"room": np.array([196, 196, 195]), "x": np.array([1, 2, 5]),
        ...                      "y": np.array([3, 3, 3])})
        >>> with tempfile.TemporaryDirectory() as folder:
        ...     plot_cell_grids(keys, cells.decode(keys), np.array([9, 1, 0]),
        ...                     f"{folder}/cells.png")
        2
    """
    for name in (x_field, y_field):
        if name not in fields:
            raise KeyError(f"{name!r} is not a field of the cells; fields: {sorted(fields)}")
    valid = np.asarray(cells) != DONE_CELL
    if not valid.any():
        return 0
    group_fields = [name for name in fields if name not in (x_field, y_field)]
    rows = np.flatnonzero(valid)
    values = np.stack([np.asarray(fields[n])[rows] for n in group_fields], axis=1)
    keys, group_of = np.unique(values, axis=0, return_inverse=True)
    groups = {tuple(k.tolist()): rows[group_of.ravel() == i] for i, k in enumerate(keys)}
    shown = sorted(sorted(groups, key=lambda k: -len(groups[k]))[:max_panels])
    xs, ys = np.asarray(fields[x_field]), np.asarray(fields[y_field])
    x_range = (int(xs[rows].min()) - 0.5, int(xs[rows].max()) + 0.5)
    y_range = (int(ys[rows].min()) - 0.5, int(ys[rows].max()) + 0.5)
    cols = min(4, max(1, len(shown)))
    n_rows = max(1, int(np.ceil(len(shown) / cols)))
    fig, axes = plt.subplots(
        n_rows, cols, figsize=(3.4 * cols, 2.4 * n_rows + 0.4), squeeze=False, layout="constrained"
    )
    counts = np.log10(1 + np.asarray(actions, dtype=np.float64))
    vmax = max(float(counts[rows].max()), 1.0)
    image = None
    for ax, key in zip(axes.ravel(), shown):
        members = groups[key]
        image = ax.scatter(
            xs[members],
            ys[members],
            c=counts[members],
            cmap="viridis",
            vmin=0,
            vmax=vmax,
            marker="s",
            s=60,
        )
        if goal is not None:
            at = members[np.asarray(cells)[members] == goal]
            ax.scatter(xs[at], ys[at], facecolors="none", edgecolors="red", marker="s", s=140)
        ax.set_xlim(*x_range)
        ax.set_ylim(*y_range)
        ax.set_title(", ".join(f"{n} {v}" for n, v in zip(group_fields, key)), fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[len(shown) :]:
        ax.axis("off")
    if image is not None:
        fig.colorbar(image, ax=axes.ravel().tolist(), label="log10(1 + actions in cell)")
    fig.suptitle(f"{int(valid.sum())} cells")
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return len(shown)


def plot_fetch_cells(
    archive: Archive, grid: float, path: str | Path | Any, cells: Any = None
) -> bool:
    """Draws a Fetch archive: its cells at the object's position (grid centres), top and
    side views, coloured by their score. ``cells`` (the run's
    :class:`~torchrl_goexplore.tasks.fetch.FetchCells`) decodes the keys of an archive that
    does not decode its own (a policy-based run's). ``False`` (nothing drawn) without a
    cell."""
    valid = archive.cells != DONE_CELL
    if cells is None:
        f = {k: v[valid] for k, v in archive.fields().items()}
    else:
        f = cells.decode(archive.cells[valid])
    if not len(f.get("ox", [])):
        return False
    xyz = [(f[k] - 128 + 0.5) * grid for k in ("ox", "oy", "oz")]
    score = archive.score[valid]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    rng = np.random.default_rng(0)
    jitter = [rng.uniform(-0.3, 0.3, len(score)) * grid for _ in range(3)]
    for ax, (i, j, name) in zip(axes, [(0, 1, "top (x, y)"), (0, 2, "side (x, z)")]):
        sc = ax.scatter(
            xyz[i] + jitter[i],
            xyz[j] + jitter[j],
            c=score,
            s=8,
            cmap="viridis",
            vmin=0,
            vmax=max(1.0, float(score.max())),
        )
        ax.set_title(f"object position, {name}")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)" if j == 1 else "z (m)")
    fig.colorbar(sc, ax=axes, label="cell score")
    title = f"{int(valid.sum())} cells (object grid {grid} m)"
    if score.min() == score.max():
        # the success reward ends the episode: it goes to the end-of-episode cell only
        title += f"; every cell scores {score.max():g} (a success is the end-of-episode cell)"
    fig.suptitle(title)
    fig.savefig(path, format="png", dpi=90)
    plt.close(fig)
    return True


def plot_maze_cells(
    archive: Archive,
    cells: Any,
    path: str | Path | Any,
    route: tuple[tuple[int, int], tuple[int, int]] | None = None,
) -> bool:
    """Draws a maze archive: the maze's walls, every cell at its place coloured by the
    length of its trajectory (the steps exploration takes to reach it), the start and the
    goal. ``cells`` is the run's :class:`~torchrl_goexplore.tasks.maze.MazeCells`, ``route``
    the ``(start, goal)`` maze cells. ``False`` (nothing drawn) without a cell."""
    valid = archive.cells != DONE_CELL
    keys = archive.cells[valid]
    if not len(keys):
        return False
    rows, cols = cells.walls.shape
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * cols, 0.9 + 0.55 * rows))
    ax.imshow(cells.walls, cmap="Greys", vmin=0, vmax=1.6, extent=(0, cols, rows, 0))
    fields = cells.decode(keys)
    x = (fields["col"] + 0.5) / cells.split
    y = (fields["row"] + 0.5) / cells.split
    lengths = archive.length[valid]
    size = max(6.0, 260.0 / cells.split**2)
    sc = ax.scatter(x, y, c=lengths, s=size, marker="s", cmap="viridis")
    fig.colorbar(sc, ax=ax, label="trajectory length (steps)")
    if route is not None:
        for (r, c), mark, name in zip(route, ("o", "*"), ("start", "goal")):
            ax.scatter([c + 0.5], [r + 0.5], marker=mark, s=220, c="red", label=name)
        ax.legend(loc="upper left", bbox_to_anchor=(1.25, 1.0), fontsize=8)
    done = archive.cells == DONE_CELL
    success = bool(done.any() and archive.score[done].max() >= 1)
    ax.set_title(f"{len(keys)} cells; goal {'reached' if success else 'not reached'}")
    ax.set_xticks(range(cols + 1))
    ax.set_yticks(range(rows + 1))
    ax.tick_params(labelsize=7)
    fig.savefig(path, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return True
