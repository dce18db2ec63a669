"""Go-Explore exploration phase on FetchPickAndPlace (gymnasium-robotics).

Run:  python examples/fetch_explore.py
The goal is fixed for the run by SEED; the exploration stops at the first trajectory that
puts the object at the goal, or after TOTAL_STEPS env steps.
"""

import json
from pathlib import Path

from tqdm import tqdm

from torchrl_goexplore.cells import DONE_CELL, FetchCells
from torchrl_goexplore.collectors import GoExploreCollector
from torchrl_goexplore.envs import FetchExploreEnvFactory

# ---- configuration -------------------------------------------------------------------
ENV_ID = "FetchPickAndPlace-v4"
TOTAL_STEPS = 50_000
CELLS_PER_ITERATION = 16
STEPS_PER_ROLLOUT = 30
SEED = 0
OUT = Path("runs/example_fetch")
# ---------------------------------------------------------------------------------------

collector = GoExploreCollector(
    FetchExploreEnvFactory(ENV_ID, seed=SEED, max_episode_steps=300),
    FetchCells(grid=0.04),
    num_cells=CELLS_PER_ITERATION,
    steps=STEPS_PER_ROLLOUT,
    total_frames=TOTAL_STEPS,
    frames_per_step=1,
    repeat_prob=0.9,  # actions held a mean of 10 steps
    seed=SEED,
)


def success_found(archive) -> bool:
    done = archive.cells == DONE_CELL
    return bool(done.any() and archive.score[done].max() >= 1)


with tqdm(total=TOTAL_STEPS, unit="step", unit_scale=True) as bar:
    for batch in collector:
        bar.update(collector.frames - bar.n)
        bar.set_postfix(cells=batch["stats"]["cells"])
        if success_found(collector.archive):
            break

archive = collector.archive
result = {"steps": collector.frames, "cells": collector.stats()["cells"]}
if success_found(archive):
    actions, _ = archive.trajectory(DONE_CELL)
    result.update(success=True, trajectory_length=len(actions))
else:
    result.update(success=False)
OUT.mkdir(parents=True, exist_ok=True)
collector.save(OUT)
print(json.dumps(result))
collector.close()
