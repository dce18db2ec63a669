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
import json
from pathlib import Path

import torch
from torchrl.collectors import Collector
from torchrl.record.loggers import CSVLogger
from tqdm import tqdm

from torchrl_goexplore.data import extract_atari_demo, replay_demonstration
from torchrl_goexplore.envs.toy import CorridorCells
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.learning import (
    PPOConfig,
    compute_advantages,
    make_loss,
    ppo_sil_update,
    stale_actor_keys,
)
from torchrl_goexplore.robustify import (
    BackwardCurriculum,
    RobustifyConfig,
    RobustifyTask,
    evaluate_actor,
    make_networks,
    make_robustify_env,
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

# the backward curriculum: one start point per demonstration, moved back as they succeed;
# the envs read the start points (and the share of episodes from the true start) at reset
curriculum = BackwardCurriculum.from_config(demos, config)
start_points = curriculum.start_points.clone()
virtual_prob = torch.tensor([curriculum.virtual_prob()])

# NUM_ENVS training envs, then the SIL actors replaying the demonstrations
env = make_robustify_env(task, demos, start_points, virtual_prob, config)
actor, critic, policy = make_networks(task)
loss = make_loss(actor, critic, config.ppo)  # clipped PPO + SIL, TorchRL's GAE inside
optimizer = torch.optim.Adam(loss.parameters(), lr=config.ppo.lr, eps=config.ppo.adam_eps)
collector = Collector(
    env,
    policy,
    frames_per_batch=env.batch_size[0] * ROLLOUT,
    total_frames=TOTAL_FRAMES,
)
logger = CSVLogger("robustify", log_dir=str(OUT))

# ---- the loop -------------------------------------------------------------------------
frames = 0
virtual_scores: list[float] = []
with tqdm(total=TOTAL_FRAMES, unit="frame") as bar:
    for batch in collector:
        # curriculum hook: finished training episodes move the start points
        virtual_scores += curriculum.report_batch(batch, num_rows=NUM_ENVS)
        start_points.copy_(curriculum.start_points)
        virtual_prob.fill_(curriculum.virtual_prob())

        batch = batch.exclude(*stale_actor_keys(actor))  # recomputed by the loss
        compute_advantages(batch, loss, critic)
        losses = ppo_sil_update(
            loss, optimizer, batch, NUM_ENVS, epochs=EPOCHS, minibatches=MINIBATCHES
        )
        collector.update_policy_weights_()

        frames += batch.numel()
        bar.update(batch.numel())
        for name, value in losses.items():
            logger.log_scalar(name, value, step=frames)
        logger.log_scalar("start_mean", float(curriculum.start_points.float().mean()), frames)
        bar.set_postfix(start=",".join(str(int(s)) for s in curriculum.start_points[:4]))
collector.shutdown()

# ---- evaluation from the true start ---------------------------------------------------
result = evaluate_actor(task, config, actor, EVAL_EPISODES, num_envs=EVAL_ENVS)
summary = {
    "explore_steps": explore_steps,
    "demo_length": len(demos[0]),
    "frames": frames,
    "start_points": curriculum.start_points.tolist(),
    **{k: v for k, v in result.items() if k != "scores"},
}
OUT.mkdir(parents=True, exist_ok=True)
(OUT / "summary.json").write_text(json.dumps(summary, indent=1))
print(json.dumps(summary))
