"""Go-Explore robustification on FetchPickAndPlace (Supplementary Algorithm 2, SI 10).

Run:  python examples/fetch_explore.py   (writes runs/example_fetch/demos)
      python examples/fetch_robustify.py
Trains from the exploration's demonstrations (object start and goal as in that run) and
evaluates from the start with sticky actions (0.25) and Gaussian actuator noise (std 0.05).
Set USE_SIL = False for the ablation of SI 3.7. The settings below are those of the run
that met 50% (0.88 after 988k steps, about 80 minutes on one core: docs, robustification
results); OBS_NORM = False feeds the raw observation, as the paper's network does.
"""

import json
from pathlib import Path

import torch

from torchrl_goexplore.data import DemoBuffer
from torchrl_goexplore.robustify import Robustifier, RobustifyConfig, RobustifyTask

# ---- configuration -------------------------------------------------------------------
ENV_ID = "FetchPickAndPlace-v4"
EXPLORATION_SEED = 0  # fixes the object start and the goal: must match the exploration
DEMOS = Path("runs/example_fetch/demos")
OUT = Path("runs/example_fetch_robustify")
MINUTES = 80.0
USE_SIL = True
OBS_NORM = True  # standardise the inputs with the demonstrations' mean and std
STICKY_PROB, NOISE_STD = 0.25, 0.05
NUM_ENVS, SIL_ENVS, ROLLOUT = 16, 2, 128
EPOCHS, MINIBATCHES, LR = 4, 4, 5e-4
EVAL_EPISODES = 50
SEED = 0
# ---------------------------------------------------------------------------------------

torch.set_num_threads(1)
if not (DEMOS / "demos.json").exists():
    raise SystemExit(f"no demonstrations at {DEMOS}: run examples/fetch_explore.py first")
buffer = DemoBuffer.load(DEMOS)
demos = [buffer.demo(i).clone() for i in range(buffer.num_demos)]

task = RobustifyTask("fetch", ENV_ID, seed=EXPLORATION_SEED)
if OBS_NORM:
    task = task.with_observation_norm(demos)
config = RobustifyConfig(
    num_envs=NUM_ENVS,
    num_sil_envs=SIL_ENVS,
    rollout_len=ROLLOUT,
    epochs=EPOCHS,
    minibatches=MINIBATCHES,
    lr=LR,
    sil_coef=0.1 if USE_SIL else 0.0,
    sticky_prob=STICKY_PROB,
    noise_std=NOISE_STD,
    seed=SEED,
)
trainer = Robustifier(task, demos, config, out=OUT)
trainer.train(minutes=MINUTES, progress=True)
result = trainer.evaluate(EVAL_EPISODES, progress=True)
trainer.save()
print(json.dumps({k: v for k, v in result.items() if k != "scores"}))
trainer.close()
