"""Go-Explore on the code corridor, end to end: explore, take the demonstration, robustify.

Run:  python examples/corridor_robustify.py [--length 12] [--frames 30000]
The corridor (``CodeCorridorEnv``) rewards only its far end, reached by a fixed code of
actions; a random policy almost never gets there. Exploration with restore finds the code,
the best trajectory becomes a demonstration, and robustification trains a policy that
reaches the end from the true start under sticky actions (0.25). The robustification part
is the same TorchRL script as ``fetch_robustify.py`` and ``atari_robustify.py``; it runs in
under a minute, so the test suite runs it.
"""

import argparse
from pathlib import Path

import torch
from torch import nn
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers import SamplerWithoutReplacement
from torchrl.modules import set_recurrent_mode
from torchrl.record.loggers import CSVLogger
from tqdm import tqdm
from utils_robustify import make_training, write_summary

from torchrl_goexplore.data import extract_atari_demo, replay_demonstration
from torchrl_goexplore.envs.toy import CorridorCells
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.learning import PPOConfig, next_state_values, stale_actor_keys
from torchrl_goexplore.robustify import (
    RobustifyConfig,
    RobustifyTask,
    evaluate_actor,
)

# ---- configuration -------------------------------------------------------------------
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--length", type=int, default=12, help="corridor length")
parser.add_argument("--frames", type=int, default=30_000, help="robustification frames")
parser.add_argument("--out", default="runs/example_corridor_robustify")
args = parser.parse_args()
LENGTH, TOTAL_FRAMES, OUT = args.length, args.frames, Path(args.out)
USE_SIL = True
NUM_ENVS, SIL_ENVS, ROLLOUT = 8, 1, 32
EPOCHS, MINIBATCHES, LR = 4, 1, 1e-3
MAX_GRAD_NORM = 0.5
EVAL_EPISODES, EVAL_ENVS = 100, 10
SEED = 0
# ---------------------------------------------------------------------------------------

torch.set_num_threads(1)
task = RobustifyTask("corridor", "corridor", corridor={"length": LENGTH})

# ---- exploration with restore, until the far end is reached ---------------------------
explorer = GoExploreCollector(
    task.gym_env, cell_repr=CorridorCells(), frames_per_batch=16 * 30, steps=30,
    frames_per_step=1, seed=SEED,
)  # fmt: skip
for _ in explorer:
    if (explorer.archive.stats().get("max_score") or 0) >= 1:
        break
explore_steps = explorer.env_steps
trajectory = extract_atari_demo(explorer.archive, source="corridor")
explorer.close()
demos = [replay_demonstration(task.gym_env, trajectory, gamma=0.99, snapshot_every=1)]

torch.manual_seed(SEED)
config = RobustifyConfig(
    num_envs=NUM_ENVS,
    num_sil_envs=SIL_ENVS,
    warmup=0,
    seed=SEED,
    ppo=PPOConfig(
        rollout_len=ROLLOUT,
        epochs=EPOCHS,
        minibatches=MINIBATCHES,
        lr=LR,
        sil_coef=0.1 if USE_SIL else 0.0,
        entropy_coeff=1e-3,
    ),
).resolved(task)  # fills in the task's settings (gamma, lag window, sticky actions, ...)
config.validate()

# the backward curriculum (one start point per demonstration, moved back as they succeed;
# the envs read the start points and the share of true starts at reset), NUM_ENVS training
# envs then the SIL actors, the task's networks, clipped PPO + SIL with TorchRL's GAE
# inside, and a TorchRL Collector (utils_robustify.py)
parts = make_training(task, demos, config, TOTAL_FRAMES)
logger = CSVLogger("robustify", log_dir=str(OUT))
rows = ReplayBuffer(
    storage=LazyTensorStorage(NUM_ENVS),
    sampler=SamplerWithoutReplacement(),
    batch_size=NUM_ENVS // MINIBATCHES,
)

# ---- the loop -------------------------------------------------------------------------
frames = 0
virtual_scores: list[float] = []
with tqdm(total=TOTAL_FRAMES, unit="frame") as bar:
    for batch in parts.collector:
        virtual_scores += parts.hook(batch, NUM_ENVS)  # finished episodes move the starts
        batch = batch.exclude(*stale_actor_keys(parts.actor))  # recomputed by the loss
        # TorchRL's GAE (the loss's value estimator) on the values recorded while
        # collecting: a recurrent critic's value needs the hidden state it acted with
        next_value = next_state_values(
            batch, parts.critic, bootstrap_truncated=config.ppo.bootstrap_truncated
        )
        batch.set(("next", "state_value"), next_value)
        parts.loss.value_estimator(batch)

        # EPOCHS passes over the training rows in minibatches of whole rows (a GRU reads
        # a row as one sequence), drawn without replacement; the SIL actors' rows join
        # every minibatch, and the loss tells them apart by their sil_mask
        rows.extend(batch[:NUM_ENVS])
        sil_rows = batch[NUM_ENVS:]
        terms = []
        with set_recurrent_mode(True):
            for _ in range(EPOCHS):
                for minibatch in rows:
                    loss_td = parts.loss(torch.cat([minibatch, sil_rows]))
                    loss = sum(v for k, v in loss_td.items() if k.startswith("loss_"))
                    parts.optimizer.zero_grad()
                    loss.backward()
                    nn.utils.clip_grad_norm_(parts.loss.parameters(), MAX_GRAD_NORM)
                    parts.optimizer.step()
                    # each term as one number: some (explained_variance) have a value
                    # per step the loss reads, whose count varies between minibatches
                    means = loss_td.detach().apply(lambda x: x.float().mean(), batch_size=[])
                    terms.append(means)
        losses = torch.stack(terms).apply(lambda x: x.mean(), batch_size=[])
        parts.collector.update_policy_weights_()

        frames += batch.numel()
        bar.update(batch.numel())
        for name, value in losses.items():
            logger.log_scalar(name, value, step=frames)
        starts = parts.curriculum.start_points
        logger.log_scalar("start_mean", float(starts.float().mean()), frames)
        bar.set_postfix(start=",".join(str(int(s)) for s in starts[:4]))
parts.collector.shutdown()

# ---- evaluation from the true start ---------------------------------------------------
result = evaluate_actor(task, config, parts.actor, EVAL_EPISODES, num_envs=EVAL_ENVS)
write_summary(
    OUT, parts, result, explore_steps=explore_steps, demo_length=len(demos[0]), frames=frames
)
