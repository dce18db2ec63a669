"""Go-Explore exploration phase on a TorchRL env (Hopper-v5), with its own cells.

Run:  python examples/mujoco_explore.py
Nothing here is specific to the library's domains: the env is TorchRL's ``GymEnv`` with
TorchRL transforms, the collector puts a ``StateRestoreTransform`` next to the ``GymEnv``
(so that every transform after it sees the restored observations) and restores the
simulator through its MuJoCo snapshot backend, and the cell representation is a few lines
written below. ``StepCounter`` is stateful: after a restore it counts the steps since the
restored state, not since the episode's start (the archive keeps the trajectory's
length). TorchRL's ``GymEnv`` steps one env a call, so a factory of gymnasium envs
(``lambda: gym.make(...)``) explores faster, in batches (docs, exploration).

A cell is where the hopper's torso is (x on a 0.1 m grid) and how high (z in 0.1 m bins).
Episodes do not end when the hopper falls (``terminate_when_unhealthy`` off): a fallen
hopper that still moves forward is a place to explore from. ISBETTER keeps, for each cell,
the trajectory with the highest return. The run reports how far forward the
archive reaches, and replays the furthest cell's actions from the start to check that
restore and replay agree.
"""

import json
from pathlib import Path

import numpy as np
import torch
from torchrl.envs import Compose, DoubleToFloat, GymEnv, StepCounter, TransformedEnv
from torchrl.envs.utils import step_mdp
from tqdm import tqdm

from torchrl_goexplore.cells import DONE_CELL, CellRepresentation
from torchrl_goexplore.explore import GoExploreCollector, save_collector

# ---- configuration -------------------------------------------------------------------
ENV_ID = "Hopper-v5"
TOTAL_STEPS = 100_000
CELLS_PER_ITERATION = 32
STEPS_PER_ROLLOUT = 50
X_GRID, Z_BIN = 0.1, 0.1  # metres
SEED = 0
OUT = Path("runs/example_hopper")
# ---------------------------------------------------------------------------------------


HOPPER_KWARGS = {
    # the torso's x in the observation (gymnasium leaves it out by default), and no
    # termination on falling
    "exclude_current_positions_from_observation": False,
    "terminate_when_unhealthy": False,
}


def make_env() -> TransformedEnv:
    """Hopper as a TorchRL env: float32 observations and an episode step count."""
    return TransformedEnv(GymEnv(ENV_ID, **HOPPER_KWARGS), Compose(DoubleToFloat(), StepCounter()))


class TorsoCells(CellRepresentation):
    """Cell = (x // X_GRID, z // Z_BIN) of the torso, packed into one int64 key."""

    fields = ("x", "z")

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        x = torch.floor(obs[..., 0].double() / X_GRID).long() + 1000  # x can be negative
        z = torch.floor(obs[..., 1].double() / Z_BIN).long().clamp(0, 255)
        return x * 256 + z

    def decode(self, keys: np.ndarray) -> dict[str, np.ndarray]:
        keys = np.asarray(keys, dtype=np.int64)
        return {"x": keys // 256 - 1000, "z": keys % 256}


collector = GoExploreCollector(
    make_env,
    cell_repr=TorsoCells(),
    frames_per_batch=CELLS_PER_ITERATION * STEPS_PER_ROLLOUT,
    steps=STEPS_PER_ROLLOUT,
    total_frames=TOTAL_STEPS,
    repeat_prob=0.9,  # actions held a mean of 10 steps
    seed=SEED,
)
with tqdm(total=TOTAL_STEPS, unit="step", unit_scale=True) as bar:
    for batch in collector:
        bar.update(collector.frames - bar.n)
        stats = batch["stats"]
        bar.set_postfix(cells=stats["cells"], best=f"{stats['max_cell_score']:.1f}")

archive = collector.archive
fields = archive.fields()
valid = archive.cells != DONE_CELL
furthest_row = int(np.argmax(np.where(valid, fields["x"], np.iinfo(np.int64).min)))
actions, rewards = archive.actions_and_rewards(int(archive.cells[furthest_row]))

# replay the furthest cell's actions from the start, in a new env seeded as the collector
# seeded its own: the same place and the same rewards
env = make_env()
env.set_seed(SEED)
td = env.reset()
replayed = []
for action in actions:
    td = env.step(td.set("action", torch.as_tensor(action)))
    replayed.append(float(td["next", "reward"]))
    td = step_mdp(td)
env.close()
summary = {
    "steps": collector.frames,
    "cells": stats["cells"],
    "furthest_x_m": round(float(td["observation"][0]), 3),
    "furthest_cell_x_m": round(int(fields["x"][furthest_row]) * X_GRID, 3),
    "best_return": float(archive.score[valid].max()),
    "furthest_trajectory_steps": len(actions),
    "replay_matches": bool(np.array_equal(np.array(replayed, dtype=rewards.dtype), rewards)),
    "frames_per_second": round(stats["frames_per_second"]),
}
collector.shutdown()
OUT.mkdir(parents=True, exist_ok=True)
save_collector(collector, OUT)
(OUT / "summary.json").write_text(json.dumps(summary, indent=1))
print(json.dumps(summary))
