"""Go-Explore exploration phase on FetchPickAndPlace (gymnasium-robotics).

Run:  python examples/fetch_explore.py
The goal is fixed for the run by SEED; the exploration stops at the first trajectory that
puts the object at the goal, or after TOTAL_STEPS env steps.
"""

import json
from pathlib import Path

from tqdm import tqdm

from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.data import DemoBuffer, extract_robotics_demos, replay_demonstration
from torchrl_goexplore.envs import FetchExploreEnvFactory
from torchrl_goexplore.explore import GoExploreCollector, save_collector
from torchrl_goexplore.tasks.fetch import FetchCells

# ---- configuration -------------------------------------------------------------------
ENV_ID = "FetchPickAndPlace-v4"
TOTAL_STEPS = 50_000
EXTRA_STEPS_AFTER_SUCCESS = 5_000  # keep exploring to find more, diverse successes
NUM_DEMOS = 10
CELLS_PER_ITERATION = 16
STEPS_PER_ROLLOUT = 30
SEED = 0
OUT = Path("runs/example_fetch")
# ---------------------------------------------------------------------------------------

collector = GoExploreCollector(
    FetchExploreEnvFactory(ENV_ID, seed=SEED, max_episode_steps=300),
    cell_repr=FetchCells(grid=0.08),
    frames_per_batch=CELLS_PER_ITERATION * STEPS_PER_ROLLOUT,
    steps=STEPS_PER_ROLLOUT,
    total_frames=TOTAL_STEPS,
    frames_per_step=1,
    repeat_prob=0.9,  # actions held a mean of 10 steps
    record_finished_min_score=1.0,  # keep every successful trajectory for demonstrations
    seed=SEED,
)


def success_found(archive) -> bool:
    done = archive.cells == DONE_CELL
    return bool(done.any() and archive.score[done].max() >= 1)


first_success = None
with tqdm(total=TOTAL_STEPS, unit="step", unit_scale=True) as bar:
    for batch in collector:
        bar.update(collector.frames - bar.n)
        bar.set_postfix(cells=batch["stats"]["cells"])
        if first_success is None and success_found(collector.archive):
            first_success = collector.frames
        if (
            first_success is not None
            and collector.frames - first_success > EXTRA_STEPS_AFTER_SUCCESS
        ):
            break

archive = collector.archive
result = {"steps": collector.frames, "cells": collector.stats()["cells"]}
if success_found(archive):
    actions, _ = archive.actions_and_rewards(DONE_CELL)
    result.update(success=True, first_success_steps=first_success, trajectory_length=len(actions))
else:
    result.update(success=False)
OUT.mkdir(parents=True, exist_ok=True)
save_collector(collector, OUT)
collector.close()

# ---- demonstrations: shortest success first, then the most different ones (SI 15.1) ----
if result["success"]:
    env_fn = FetchExploreEnvFactory(ENV_ID, seed=SEED, max_episode_steps=300)
    trajectories = extract_robotics_demos(archive, count=NUM_DEMOS, source=str(OUT))
    demos = [replay_demonstration(env_fn, t, gamma=0.99, snapshot_every=10) for t in trajectories]
    buffer = DemoBuffer(sum(d.batch_size[0] for d in demos), scratch_dir=OUT / "demos_scratch")
    for demo in demos:
        buffer.add_demo(demo, source=str(OUT))
    buffer.save(OUT / "demos")
    result["demos"] = buffer.lengths()
print(json.dumps(result))
