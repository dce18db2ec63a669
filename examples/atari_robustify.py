"""Go-Explore robustification on an Atari game (Supplementary Algorithm 2).

Run:  python examples/atari_explore.py   (writes runs/example_atari/demos)
      python examples/atari_robustify.py
Edit the configuration block below; everything else reads top to bottom. The policy is
trained with the backward curriculum, clipped PPO and the SIL loss on the deterministic
emulator (sticky actions and no-ops on policy steps only) and evaluated from the true start
with ALE's sticky actions (0.25) and up to 30 no-ops.
"""

import json
from pathlib import Path

import torch

from torchrl_goexplore.data import DemoBuffer, reward_multiplier
from torchrl_goexplore.robustify import Robustifier, RobustifyConfig, RobustifyTask

# ---- configuration -------------------------------------------------------------------
ENV_ID = "ALE/MontezumaRevenge-v5"
DEMOS = Path("runs/example_atari/demos")  # a DemoBuffer (goexplore demos writes buffer/)
OUT = Path("runs/example_atari_robustify")
MINUTES = 10.0
# The paper's network is (64, 128, 128) filters, 800 units, RGB frames; on a CPU the
# narrower one below trains about four times faster.
WIDTHS, HIDDEN, GREY = (32, 64, 64), 256, True
NUM_ENVS, SIL_ENVS, ROLLOUT = 8, 1, 128
EVAL_EPISODES = 20
SEED = 0
# ---------------------------------------------------------------------------------------

torch.set_num_threads(1)
if not (DEMOS / "demos.json").exists():
    raise SystemExit(f"no demonstrations at {DEMOS}: run examples/atari_explore.py first")
buffer = DemoBuffer.load(DEMOS)
demos = [buffer.demo(i).clone() for i in range(buffer.num_demos)]

task = RobustifyTask("atari", ENV_ID, hidden=HIDDEN, widths=WIDTHS, grey=GREY)
config = RobustifyConfig(
    num_envs=NUM_ENVS,
    num_sil_envs=SIL_ENVS,
    rollout_len=ROLLOUT,
    reward_multiplier=reward_multiplier(buffer, c=10.0),  # SI 15.2
    seed=SEED,
)
trainer = Robustifier(task, demos, config, out=OUT)
trainer.train(minutes=MINUTES, progress=True)
print(json.dumps({k: v for k, v in trainer.summary().items() if k != "evaluations"}))

result = trainer.evaluate(EVAL_EPISODES, progress=True)
trainer.save()  # the plots now include the evaluation
print(json.dumps({k: v for k, v in result.items() if k != "scores"}))
trainer.close()
