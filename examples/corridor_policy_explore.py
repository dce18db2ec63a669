"""Policy-based Go-Explore on the code corridor, without simulator restore (Algorithm 3).

Run:  python examples/corridor_policy_explore.py [--length 14] [--frames 150000] [--out DIR]
The corridor (``CodeCorridorEnv``) pays only at its far end, reached by a fixed code of
actions; a random policy drifts backwards and almost never gets there. Here nothing is
restored: every episode starts at position 0, a goal-conditioned policy returns along the
stored cell trajectory of a goal cell drawn from the :class:`PolicyArchive`
(:class:`GoalRewardTransform` pays the sub-goal rewards), and once at the goal the episode
explores (random actions held ``Geom(1/20)`` steps with p = 0.5, else the policy toward
exploration goals, the positions next to the last one reached). The library's
:class:`GoalSelector` draws the goals, :class:`ExplorationMode` switches to exploration. PPO
trains on the returning steps only; the archive grows from every step's game reward. At the
end, 100 test episodes return to the archive's best cell (the far end once found), beside
plain PPO (no goals, no archive) trained on the same number of frames.

No sticky actions here: the corridor's only stochasticity is the policy's. The test samples
the policy's actions (it also reports its greedy actions). The no-progress limits are
``2 * length`` steps, not the paper's 1,000, which would outlast the corridor's own limit.
Once the far end is found it is drawn as a goal with probability ``FAR_END_PROB``: the far
end is terminal, so the archive keeps it as its end-of-episode cell, which plain selection
never draws.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import (
    InteractionType,
    TensorDictModule,
    TensorDictSequential,
    set_interaction_type,
)
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import Compose, InitTracker, RewardSum, TransformedEnv
from torchrl.envs.utils import step_mdp
from torchrl.modules import ProbabilisticActor
from torchrl.objectives import ClipPPOLoss, ValueEstimators
from torchrl.record.loggers import CSVLogger

from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.envs.batched import BatchedGymEnv
from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells
from torchrl_goexplore.policy_explore.exploring import ExplorationMode
from torchrl_goexplore.policy_explore.goals import FieldOneHot, GoalRewardTransform, PolicyArchive
from torchrl_goexplore.policy_explore.learning import end_returns_at_goal
from torchrl_goexplore.policy_explore.transforms import GoalSelector
from torchrl_goexplore.seeds import stream_seed

# ---- configuration -------------------------------------------------------------------
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--length", type=int, default=14, help="corridor length")
parser.add_argument("--actions", type=int, default=4, help="actions of the corridor")
parser.add_argument("--frames", type=int, default=150_000, help="frames of each method")
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--out", default="runs/example_corridor_policy_explore")
args = parser.parse_args()
LENGTH, NUM_ACTIONS, TOTAL_FRAMES, SEED = args.length, args.actions, args.frames, args.seed
OUT = Path(args.out)
MAX_STEPS = 4 * LENGTH  # the corridor's own truncation
NUM_ENVS, ROLLOUT = 16, 64
EPOCHS, MINIBATCHES, LR, GAMMA, LAMBDA = 4, 4, 1e-3, 0.99, 0.95
CLIP, ENTROPY_COEF, HIDDEN = 0.1, 1e-2, 64
RANDOM_EXPLORE_PROB, HOLD_MEAN = 0.5, 20  # RANDSELECT; random actions held Geom(1/20)
PATIENCE = 2 * LENGTH  # the no-progress limit: far below the paper's 1,000 for a short task
FAR_END_PROB = 0.5
TEST_EPISODES = 100
CELLS = CorridorCells(length=LENGTH)
FAR_END = LENGTH  # the cell key of the far end (its position)
# ---------------------------------------------------------------------------------------

torch.set_num_threads(1)
torch.manual_seed(SEED)


def corridor() -> CodeCorridorEnv:
    return CodeCorridorEnv(length=LENGTH, num_actions=NUM_ACTIONS, code_seed=SEED)


def draw_goal(archive: PolicyArchive, start: int, rng: np.random.Generator) -> int | None:
    """SELECTCELL, with the far end (the end-of-episode cell, which plain selection never
    draws) drawn with probability ``FAR_END_PROB`` once it is found."""
    if len(archive) == 0:
        return None  # nothing known yet: explore from the start
    found = DONE_CELL in archive and archive.score[archive.row(DONE_CELL)] > 0
    if found and rng.random() < FAR_END_PROB:
        return DONE_CELL
    return int(archive.sample(1, rng)[0])


class GoalMLP(nn.Module):
    """An MLP on ``[observation, goal]``; the policy divides its logits by the temperature."""

    def __init__(self, in_features: int, out_features: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(in_features, HIDDEN), nn.Tanh(), nn.Linear(HIDDEN, HIDDEN), nn.Tanh(),
            nn.Linear(HIDDEN, out_features),
        )  # fmt: skip

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        *features, temperature = inputs
        return self.net(torch.cat(features, -1)) / temperature


def make_env(
    num_envs: int,
    goal_conditioned: bool,
    archive: PolicyArchive | None = None,
    fixed_goal: int | None = None,
):
    """Corridors, the game score (RewardSum of the game reward), then the goal transforms:
    the final goal drawn at each reset (``fixed_goal``: always that one) from ``archive`` (a
    new one if ``None``), the return along its trajectory, then RANDSELECT."""
    base = BatchedGymEnv(corridor, num_envs, seed=SEED)
    if not goal_conditioned:
        return TransformedEnv(base, Compose(InitTracker(), RewardSum())), None
    if archive is None:
        archive = PolicyArchive(score_key=("next", "episode_reward"))
    goals = GoalRewardTransform(
        CELLS,
        FieldOneHot(CELLS, {"position": LENGTH + 1}),
        return_patience=PATIENCE,
        explore_patience=PATIENCE,
        known_cells=archive,
    )
    selector = GoalSelector(
        goals, archive, draw=draw_goal, fixed_goal=fixed_goal, terminal_goal=FAR_END,
        seed=stream_seed(SEED, "choices"),
    )  # fmt: skip
    explore = ExplorationMode(
        goals, CELLS.neighbours, archive, random_prob=RANDOM_EXPLORE_PROB, hold_mean=HOLD_MEAN,
        seed=stream_seed(SEED, "noops"),
    )  # fmt: skip
    env = TransformedEnv(base, Compose(InitTracker(), RewardSum(), selector, goals, explore))
    return env, archive


def make_networks(goal_size: int):
    obs_keys = ["observation"] + (["goal"] if goal_size else [])
    in_features = LENGTH + 1 + goal_size
    temperature = ["entropy_temperature"] if goal_size else ["one"]
    logits = TensorDictModule(GoalMLP(in_features, NUM_ACTIONS), obs_keys + temperature, ["logits"])
    actor = ProbabilisticActor(
        logits, in_keys=["logits"], distribution_class=torch.distributions.Categorical,
        return_log_prob=True,
    )  # fmt: skip
    critic = TensorDictModule(GoalMLP(in_features, 1), obs_keys + ["one"], ["state_value"])
    return actor, critic


def add_one(td: TensorDictBase) -> TensorDictBase:
    """A constant temperature of 1 (the critic, and plain PPO's policy)."""
    one = torch.ones(*td.batch_size, 1)
    td["one"] = one
    if ("next", "observation") in td.keys(True):
        td["next", "one"] = one
    return td


def ppo_update(loss: ClipPPOLoss, optimizer, batch: TensorDictBase) -> dict[str, float]:
    """GAE on the whole batch ``[B, T]``, then clipped PPO on the returning steps only."""
    batch = add_one(batch.exclude("logits"))
    with torch.no_grad():
        loss.value_estimator(batch)
    train = batch.reshape(-1)
    if "exploring" in train.keys():
        train = train[~train["exploring"]]  # exploration steps carry no PPO gradient
    totals: dict[str, float] = {}
    if train.shape[0] == 0:
        return totals
    for _ in range(EPOCHS):
        for idx in torch.randperm(train.shape[0]).chunk(MINIBATCHES):
            losses = loss(add_one(train[idx]))
            total = losses["loss_objective"] + losses["loss_critic"] + losses["loss_entropy"]
            optimizer.zero_grad()
            total.backward()
            nn.utils.clip_grad_norm_(loss.parameters(), 0.5)
            optimizer.step()
            for k in ("loss_objective", "loss_critic", "loss_entropy"):
                share = float(losses[k].detach()) / (EPOCHS * MINIBATCHES)
                totals[k] = totals.get(k, 0.0) + share
    return totals


def train(goal_conditioned: bool, logger: CSVLogger) -> tuple:
    env, archive = make_env(NUM_ENVS, goal_conditioned)
    goal_size = env.observation_spec["goal"].shape[-1] if goal_conditioned else 0
    actor, critic = make_networks(goal_size)
    one = TensorDictModule(lambda o: torch.ones(*o.shape[:-1], 1), ["observation"], ["one"])
    policy = TensorDictSequential(one, actor)
    loss = ClipPPOLoss(actor, critic, clip_epsilon=CLIP, entropy_coeff=ENTROPY_COEF)
    loss.make_value_estimator(ValueEstimators.GAE, gamma=GAMMA, lmbda=LAMBDA)
    optimizer = torch.optim.Adam(loss.parameters(), lr=LR)
    collector = Collector(
        env, policy, frames_per_batch=NUM_ENVS * ROLLOUT, total_frames=TOTAL_FRAMES
    )
    name, frames, first_reward = ("goexplore" if goal_conditioned else "ppo"), 0, None
    for batch in collector:
        frames += batch.numel()
        game = batch["next", "episode_reward"][batch["next", "done"]]
        if first_reward is None and bool((game > 0).any()):
            first_reward = frames
        if goal_conditioned:
            # CELLS(td) would read the next observation where there is one: map each one
            batch["cell"] = CELLS.cells(batch["observation"])
            batch["next", "cell"] = CELLS.cells(batch["next", "observation"])
            archive.update_from_batch(batch)  # the game reward: the RewardSum score
            end_returns_at_goal(batch)  # the return ends where the final goal is reached
            logger.log_scalar(f"{name}/cells", len(archive), step=frames)
            logger.log_scalar(f"{name}/exploring", float(batch["exploring"].float().mean()), frames)
        for k, v in ppo_update(loss, optimizer, batch).items():
            logger.log_scalar(f"{name}/{k}", v, step=frames)
        logger.log_scalar(f"{name}/episodes", game.numel(), frames)
        logger.log_scalar(f"{name}/far_end_episodes", int((game > 0).sum()), frames)
        collector.update_policy_weights_()
    collector.shutdown()
    return actor, archive, frames, first_reward


@torch.no_grad()
def test(actor, archive: PolicyArchive | None, mode: InteractionType) -> dict:
    """``TEST_EPISODES`` episodes from the start, the policy's actions sampled
    (``RANDOM``) or its most likely ones (``MODE``); with an archive, the goal is its best
    cell. A reached episode is one that paid the game reward."""
    with set_interaction_type(mode):
        return _test(actor, archive)


def _test(actor, archive: PolicyArchive | None) -> dict:
    goal = None if archive is None else archive.best_cell(include_done=True)
    env, _ = make_env(TEST_EPISODES, archive is not None, archive=archive, fixed_goal=goal)
    td = add_one(env.reset())
    score = torch.zeros(TEST_EPISODES)
    for _ in range(MAX_STEPS):
        td = env.step(add_one(actor(td)))
        score = torch.maximum(score, td["next", "episode_reward"].reshape(-1))
        td = step_mdp(td)
    return {"reached_rate": float((score > 0).float().mean()), "score": float(score.mean())}


# ---- the two runs and the test --------------------------------------------------------
logger = CSVLogger("policy_explore", log_dir=str(OUT))
start = time.perf_counter()
actor, archive, frames, first_found = train(True, logger)
stats = archive.stats()
goexplore = {
    "frames": frames,
    "cells": stats["cells"],
    "far_end_found": bool((stats["finished_score"] or 0) > 0),
    "far_end_found_at_frame": first_found,
    "test_goal": archive.best_cell(include_done=True),
    **test(actor, archive, InteractionType.RANDOM),
    "greedy": test(actor, archive, InteractionType.MODE),
}
goexplore_s = time.perf_counter() - start
ppo_actor, _, ppo_frames, ppo_first = train(False, logger)
ppo = {
    "frames": ppo_frames,
    "far_end_found_at_frame": ppo_first,
    **test(ppo_actor, None, InteractionType.RANDOM),
}
summary = {
    "length": LENGTH,
    "num_actions": NUM_ACTIONS,
    "seed": SEED,
    "sticky_actions": 0.0,
    "goexplore": goexplore,
    "ppo": ppo,
    "goexplore_seconds": round(goexplore_s, 1),
    "seconds": round(time.perf_counter() - start, 1),
}
OUT.mkdir(parents=True, exist_ok=True)
(OUT / "summary.json").write_text(json.dumps(summary, indent=1))
print(json.dumps(summary))
