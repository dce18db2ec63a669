"""Go-Explore robustification on an Atari game (Supplementary Algorithm 2).

Run:  python examples/atari_explore.py   (writes runs/example_atari/demos)
      python examples/atari_robustify.py
A TorchRL training script, top to bottom: the env stack of robustification (backward
starts from the demonstrations, sticky actions and no-ops on policy steps, SIL actors), a
TorchRL ``Collector``, TorchRL's GAE, clipped PPO + SIL, the curriculum hook that reads the
finished episodes of each batch, and an evaluation from the true start with ALE's sticky
actions (0.25) and up to 30 no-ops. ``goexplore robustify`` runs the same parts
(``Robustifier``) with checkpoints, plots and periodic evaluations.
"""

from pathlib import Path

import torch
from torch import nn
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers import SamplerWithoutReplacement
from torchrl.modules import set_recurrent_mode
from torchrl.record.loggers import CSVLogger
from tqdm import tqdm
from utils_robustify import make_training, write_summary

from torchrl_goexplore.data import DemoBuffer, reward_multiplier
from torchrl_goexplore.learning import PPOConfig, next_state_values, stale_actor_keys
from torchrl_goexplore.robustify import (
    RobustifyConfig,
    RobustifyTask,
    evaluate_actor,
)

# ---- configuration -------------------------------------------------------------------
ENV_ID = "ALE/MontezumaRevenge-v5"
DEMOS = Path("runs/example_atari/demos")  # a DemoBuffer (goexplore demos writes buffer/)
OUT = Path("runs/example_atari_robustify")
TOTAL_FRAMES = 200_000
USE_SIL = True
# The paper's network is (64, 128, 128) filters, 800 units, RGB frames; on a CPU the
# narrower one below trains about four times faster.
WIDTHS, HIDDEN, GREY = (32, 64, 64), 256, True
NUM_ENVS, SIL_ENVS, ROLLOUT = 8, 1, 128
EPOCHS, MINIBATCHES, LR = 4, 1, 2.5e-4
MAX_GRAD_NORM = 0.5
EVAL_EPISODES, EVAL_ENVS = 20, 10
SEED = 0
# ---------------------------------------------------------------------------------------

torch.set_num_threads(1)
if not (DEMOS / "demos.json").exists():
    raise SystemExit(f"no demonstrations at {DEMOS}: run examples/atari_explore.py first")
buffer = DemoBuffer.load(DEMOS)
demos = [buffer.demo(i).clone() for i in range(buffer.num_demos)]
task = RobustifyTask("montezuma", ENV_ID, hidden=HIDDEN, widths=WIDTHS, grey=GREY)

torch.manual_seed(SEED)
config = RobustifyConfig(
    num_envs=NUM_ENVS,
    num_sil_envs=SIL_ENVS,
    reward_multiplier=reward_multiplier(buffer, c=10.0),
    seed=SEED,
    ppo=PPOConfig(
        rollout_len=ROLLOUT,
        epochs=EPOCHS,
        minibatches=MINIBATCHES,
        lr=LR,
        sil_coef=0.1 if USE_SIL else 0.0,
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
write_summary(OUT, parts, result, frames=frames)
