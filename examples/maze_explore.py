"""Go-Explore exploration phase on a robot maze (gymnasium-robotics PointMaze / AntMaze).

Run:  python examples/maze_explore.py            (PointMaze_Large: the goal in ~10k steps)
      python examples/maze_explore.py --env AntMaze_UMaze-v5 --steps 300000

The maze starts the agent in its bottom-left corner and puts the goal in the farthest
corner (``MAZE_ROUTES``); the reward is the maze's sparse one, 1 within 0.45 of the goal,
where the episode ends. A cell is the agent's (x, y) on the grid of the maze's own cells
(``MazeCells``, SPLIT x SPLIT cells per maze cell). Exploration restores the MuJoCo
simulator exactly, keeps every successful trajectory, and stops EXTRA_STEPS after the
first success. The run logs through TorchRL's CSV logger, draws the archive over the maze
(``archive.png``), and turns the shortest successes into demonstrations for
``examples/maze_robustify.py``.
"""

import argparse
import json
from pathlib import Path

from torchrl.record.loggers.csv import CSVLogger
from tqdm import tqdm

from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.data import DemoBuffer, extract_robotics_demos, replay_demonstration
from torchrl_goexplore.envs.maze import MazeEnvFactory
from torchrl_goexplore.explore import GoExploreCollector, save_collector
from torchrl_goexplore.plot import plot_maze_cells
from torchrl_goexplore.tasks import MazeCells, MazeTask

# ---- configuration -------------------------------------------------------------------
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--env", default="PointMaze_Large-v3")
parser.add_argument("--steps", type=int, default=200_000, help="env steps at most")
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--out", default="runs/example_maze")
args = parser.parse_args()
ENV_ID, TOTAL_STEPS, SEED, OUT = args.env, args.steps, args.seed, Path(args.out)
EXTRA_STEPS = 20_000  # explore on after the first success: more, diverse successes
SPLIT = 1  # cells along a maze cell's side
CELLS_PER_ITERATION = 16
STEPS_PER_ROLLOUT = 50
NUM_DEMOS = 10
GAMMA = MazeTask.demo_gamma  # the returns' discount, the one robustification trains with
# ---------------------------------------------------------------------------------------

make_env = MazeEnvFactory(ENV_ID, seed=SEED)  # picklable: workers can build it too
probe = make_env()
maze = probe.unwrapped.maze
cells = MazeCells(maze.maze_map, maze.maze_size_scaling, SPLIT)
probe.close()

collector = GoExploreCollector(
    make_env,
    cell_repr=cells,
    frames_per_batch=CELLS_PER_ITERATION * STEPS_PER_ROLLOUT,
    steps=STEPS_PER_ROLLOUT,
    total_frames=TOTAL_STEPS,
    frames_per_step=1,
    repeat_prob=0.9,  # actions held a mean of 10 steps
    record_finished_min_score=1.0,  # keep every successful trajectory
    seed=SEED,
)
logger = CSVLogger(exp_name="explore", log_dir=str(OUT))


def success_found(archive) -> bool:
    done = archive.cells == DONE_CELL
    return bool(done.any() and archive.score[done].max() >= 1)


first_success = None
with tqdm(total=TOTAL_STEPS, unit="step", unit_scale=True) as bar:
    for batch in collector:
        stats = batch["stats"]
        bar.update(collector.frames - bar.n)
        bar.set_postfix(cells=stats["cells"], success=first_success is not None)
        logger.log_scalar("cells", stats["cells"], step=collector.frames)
        if first_success is None and success_found(collector.archive):
            first_success = collector.frames
        if first_success is not None and collector.frames - first_success >= EXTRA_STEPS:
            break

archive = collector.archive
stats = collector.stats()
summary = {
    "env": ENV_ID,
    "steps": collector.frames,
    "cells": stats["cells"],
    "seconds": round(stats["seconds"], 1),
    "steps_per_second": round(stats["frames_per_second"]),
    "success": success_found(archive),
    "first_success_steps": first_success,
}
OUT.mkdir(parents=True, exist_ok=True)
save_collector(collector, OUT)
collector.shutdown()
plot_maze_cells(archive, cells, OUT / "archive.png", make_env.route())

# ---- demonstrations: the shortest success first, then the most different (SI 15.1) ----
if summary["success"]:
    trajectories = extract_robotics_demos(archive, count=NUM_DEMOS, source=str(OUT))
    demos = [
        replay_demonstration(make_env, t, gamma=GAMMA, snapshot_every=10) for t in trajectories
    ]
    buffer = DemoBuffer(sum(d.batch_size[0] for d in demos), scratch_dir=OUT / "demos_scratch")
    for demo in demos:
        buffer.add_demo(demo, source=str(OUT))
    buffer.save(OUT / "demos")
    summary["demo_lengths"] = buffer.lengths()
(OUT / "summary.json").write_text(json.dumps(summary, indent=1))
print(json.dumps(summary))
