"""Go-Explore exploration phase on an Atari game (Supplementary Algorithm 1).

Run:  python examples/atari_explore.py
Edit the configuration block below; everything else reads top to bottom.
"""

import json
from pathlib import Path

from torchrl.record.loggers import CSVLogger
from tqdm import tqdm

from torchrl_goexplore.data import (
    DemoBuffer,
    extract_atari_demo,
    replay_demonstration,
    reward_multiplier,
)
from torchrl_goexplore.envs import AtariExploreEnvFactory
from torchrl_goexplore.explore import GoExploreCollector, save_collector
from torchrl_goexplore.plot import plot_progress, plot_rooms
from torchrl_goexplore.tasks.montezuma import MontezumaCells, MontezumaSelectionWeights

# ---- configuration -------------------------------------------------------------------
ENV_ID = "ALE/MontezumaRevenge-v5"
TOTAL_FRAMES = 400_000  # emulator frames (frame skip 4: 4 frames per step)
CELLS_PER_ITERATION = 100  # K
STEPS_PER_ROLLOUT = 100  # L
WORKERS = 1
SEED = 0
OUT = Path("runs/example_atari")
# ---------------------------------------------------------------------------------------

env_fn = AtariExploreEnvFactory(ENV_ID, obs_type="ram", end_on_life_loss=True)
cells = MontezumaCells(grid=16, x_repeat=2)  # the paper's cells: 8 pixels wide, 16 high
weights = MontezumaSelectionWeights(reset_on_improve=True)
collector = GoExploreCollector(
    env_fn,
    cell_repr=cells,
    frames_per_batch=CELLS_PER_ITERATION * STEPS_PER_ROLLOUT,
    steps=STEPS_PER_ROLLOUT,
    total_frames=TOTAL_FRAMES,
    num_workers=WORKERS,
    weights=weights,
    seed=SEED,
)
OUT.mkdir(parents=True, exist_ok=True)
logger = CSVLogger(exp_name="logs", log_dir=str(OUT))

with tqdm(total=TOTAL_FRAMES, unit="frame", unit_scale=True) as bar:
    for batch in collector:
        stats = batch["stats"]
        bar.update(stats["frames"] - bar.n)
        bar.set_postfix(cells=stats["cells"], rooms=stats["rooms"], score=stats["max_cell_score"])
        for key in ("cells", "rooms", "max_cell_score"):
            logger.log_scalar(key, float(stats[key]), step=stats["frames"])
        collector.history.append(
            {k: stats[k] for k in ("frames", "cells", "rooms", "max_score", "max_cell_score")}
        )

save_collector(collector, OUT)
plot_progress(collector.history, OUT / "progress.png")
plot_rooms(collector.archive, ENV_ID, OUT / "rooms.png", montezuma=True)
print(json.dumps(collector.stats()))
collector.close()

# ---- demonstration: the best finished trajectory, replayed with pixel observations ----
trajectory = extract_atari_demo(collector.archive, source=str(OUT))
demo = replay_demonstration(
    AtariExploreEnvFactory(ENV_ID, obs_type="rgb", end_on_life_loss=True),
    trajectory,
    gamma=0.999,
    snapshot_every=min(100, len(trajectory)),
)
buffer = DemoBuffer(demo.batch_size[0], scratch_dir=OUT / "demos_scratch")
buffer.add_demo(demo, source=str(OUT))
buffer.save(OUT / "demos")
print(
    json.dumps(
        {
            "demo_length": len(trajectory),
            "demo_score": trajectory.score,
            "reward_multiplier": reward_multiplier(buffer),
        }
    )
)
