"""This library's robustification loop beside TorchRL's own PPO script, at the same
settings, on one machine in one run: collection and optimisation rates of both.

TorchRL's sota-implementations PPO scripts are not in the pip package; take a copy of them
from the pytorch/rl repository at the installed version (outside this package), and give
their folder as ``--torchrl-ppo``:

    git clone --depth 1 --branch v0.14.1 https://github.com/pytorch/rl /tmp/rl
    pip install hydra-core            # the scripts' config system
    python benchmarks/torchrl_ppo_side_by_side.py --torchrl-ppo /tmp/rl/sota-implementations/ppo \\
        --demos runs/mr-key --batches 6
    python benchmarks/torchrl_ppo_side_by_side.py --torchrl-ppo /tmp/rl/sota-implementations/ppo \\
        --demos runs/fetch0-demos10 --batches 6

Atari (``ppo_atari.py``, the Nature CNN 32/64/64 + FC 512 on 84x84 grey frames): this
library runs ``goexplore robustify`` with the same widths (``--widths 32,64,64 --hidden 512
--grey``; its 105x80 frames and the GRU 512 above the FC layer are the paper's network's),
the same number of envs (8), 128 steps an env a batch (TorchRL's 4096 frames at frame skip
4), 3 epochs and 4 minibatches, and neither SIL actors nor the SIL term. MuJoCo
(``ppo_mujoco.py``, whose gymnasium backend runs one env, MLPs of two tanh layers of 64):
this library runs Fetch robustification without the curriculum (``--plain-ppo``) with the
same network (``--network mlp --hidden 64``) on one env, 2048 steps a batch, the same
epochs, and one minibatch (its minibatches split the envs); TorchRL's minibatch is set to
the whole batch to match. Both sides compute GAE with TorchRL's vectorized recursion
(the scripts' ``vectorized=True``; this library's ``--vectorized-gae``).

Each side runs as its own command, one after the other; the rates are the medians over
the batches after the first (the first pays the start: env processes, allocations).
TorchRL's ``training`` time holds its three GAE passes and its replay-buffer fills as well
as the updates, as this library's optimisation holds its GAE. Rates count agent steps
(TorchRL's frames divided by the frame skip). TorchRL's ``Resize`` needs torchvision; where
no torchvision loads (a CUDA-only wheel on a CPU machine), ``--torchvision-stub`` gives
the script a ``resize`` that calls ``torch.nn.functional.interpolate`` as torchvision does
on tensors (bilinear, antialiased). Prints one JSON line.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

FRAME_SKIP = 4  # the ALE v5 envs' and TorchRL's Atari script's
_STUB = """
import torch.nn.functional as F


def resize(img, size, interpolation="bilinear", antialias=True):
    return F.interpolate(
        img, size=list(size), mode=str(interpolation), align_corners=False, antialias=antialias
    )
"""


def scalar_series(root: Path, name: str) -> list[float]:
    """The values of a TorchRL CSV logger's scalar ``name`` under ``root``, in step order."""
    files = [p for p in root.rglob(f"{name}.csv") if p.is_file()]
    if len(files) != 1:
        raise RuntimeError(f"expected one {name}.csv under {root}, found {len(files)}")
    with files[0].open() as f:
        rows = [(float(step), float(value)) for step, value in csv.reader(f)]
    return [value for _, value in sorted(rows)]


def median_after_first(values: list[float]) -> float:
    """The median of the batches after the first (the first pays the start)."""
    if len(values) < 2:
        raise RuntimeError(f"need at least 2 batches, got {len(values)}")
    return statistics.median(values[1:])


def torchvision_stub(folder: Path) -> Path:
    """A ``torchvision`` package of one ``transforms.functional.resize`` in ``folder``."""
    package = folder / "torchvision" / "transforms"
    package.mkdir(parents=True)
    (folder / "torchvision" / "__init__.py").write_text("")
    (package / "__init__.py").write_text("")
    (package / "functional.py").write_text(textwrap.dedent(_STUB))
    return folder


def run(command: list[str], cwd: Path, env: dict[str, str]) -> None:
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr[-3000:]}")


def torchrl_rates(
    script: Path, overrides: list[str], steps_per_batch: int, work: Path, env: dict[str, str]
) -> dict[str, float]:
    """Runs TorchRL's script with CSV logging; its per-batch ``time/collecting`` and
    ``time/training`` (each logged batch's own, the script's timer being reset every batch
    in runs of under 1000 batches) as agent steps a second."""
    out = work / "torchrl"
    # the script makes its env with gymnasium.make, for which gymnasium-robotics must have
    # registered its envs first; its utils_*.py import from the script's folder after Hydra
    # has changed the working directory
    launch = (
        "import runpy, sys, gymnasium_robotics; "
        f"sys.path.insert(0, {str(script.parent.resolve())!r}); "
        f"runpy.run_path({script.name!r}, run_name='__main__')"
    )
    command = [sys.executable, "-c", launch, *overrides, "logger.backend=csv"]
    run([*command, f"hydra.run.dir={out}"], script.parent, env)
    collect = scalar_series(out, "collecting")
    train = scalar_series(out, "training")
    return {
        "collection_steps_per_second": steps_per_batch / median_after_first(collect),
        "optimisation_steps_per_second": steps_per_batch / median_after_first(train),
        "batches": len(collect),
    }


def library_rates(arguments: list[str], work: Path, env: dict[str, str]) -> dict[str, float]:
    """Runs ``goexplore robustify``; its per-batch ``collect_fps`` and ``optim_fps`` (env
    steps a second) from its CSV logs."""
    out = work / "goexplore"
    command = [sys.executable, "-m", "torchrl_goexplore.cli", "robustify", "--out", str(out)]
    run([*command, *arguments, "--logger", "csv"], Path.cwd(), env)
    collect = scalar_series(out, "collect_fps")
    optim = scalar_series(out, "optim_fps")
    return {
        "collection_steps_per_second": median_after_first(collect),
        "optimisation_steps_per_second": median_after_first(optim),
        "batches": len(collect),
    }


def atari_settings(env_id: str, demos: str, batches: int) -> tuple[list[str], list[str], int]:
    envs, rollout, epochs, minibatches = 8, 128, 3, 4
    steps = envs * rollout
    torchrl = [
        f"env.env_name={env_id}",
        f"env.num_envs={envs}",
        f"collector.frames_per_batch={steps * FRAME_SKIP}",
        f"collector.total_frames={steps * FRAME_SKIP * batches}",
        f"loss.mini_batch_size={steps * FRAME_SKIP // minibatches}",
        f"loss.ppo_epochs={epochs}",
        "logger.test_interval=1000000000000",  # its one test, before the first batch
        "logger.num_test_episodes=1",
    ]
    ours = [
        *("--demos", demos, "--frames", str(steps * batches), "--num-envs", str(envs)),
        *("--rollout-len", str(rollout), "--epochs", str(epochs)),
        *("--minibatches", str(minibatches), "--widths", "32,64,64", "--hidden", "512"),
        *("--grey", "--no-sil", "--sil-envs", "0", "--eval-every", str(steps * batches * 10)),
        *("--vectorized-gae", "--conv-dtype", "float32"),  # TorchRL's float32 convolutions
    ]
    return torchrl, ours, steps


def mujoco_settings(env_id: str, demos: str, batches: int) -> tuple[list[str], list[str], int]:
    steps, epochs = 2048, 10
    torchrl = [
        f"env.env_name={env_id}",
        f"collector.frames_per_batch={steps}",
        f"collector.total_frames={steps * batches}",
        f"loss.mini_batch_size={steps}",
        f"loss.ppo_epochs={epochs}",
        "logger.test_interval=1000000000000",
        "logger.num_test_episodes=1",
    ]
    ours = [
        *("--demos", demos, "--frames", str(steps * batches), "--num-envs", "1"),
        *("--rollout-len", str(steps), "--epochs", str(epochs), "--minibatches", "1"),
        *("--network", "mlp", "--hidden", "64", "--vectorized-gae"),
        *("--plain-ppo", "--no-sil", "--sil-envs", "0", "--eval-every", str(steps * batches * 10)),
    ]
    return torchrl, ours, steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--torchrl-ppo", required=True, help="sota-implementations/ppo")
    parser.add_argument("--demos", required=True, help="a `goexplore demos` folder")
    parser.add_argument("--batches", type=int, default=6)
    parser.add_argument("--torchvision-stub", action="store_true")
    parser.add_argument("--python-path", default="", help="extra PYTHONPATH for the script")
    args = parser.parse_args()
    report = json.loads((Path(args.demos) / "report.json").read_text())
    env_id = report["exploration"]["env"]
    atari = env_id.startswith("ALE/")
    settings = atari_settings if atari else mujoco_settings
    torchrl_args, our_args, steps = settings(env_id, args.demos, args.batches)
    script = Path(args.torchrl_ppo) / ("ppo_atari.py" if atari else "ppo_mujoco.py")
    with tempfile.TemporaryDirectory(prefix="side-by-side-") as tmp:
        work = Path(tmp)
        paths = [p for p in (args.python_path, os.environ.get("PYTHONPATH", "")) if p]
        if args.torchvision_stub:
            paths.insert(0, str(torchvision_stub(work / "stub")))
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
        torchrl = torchrl_rates(script, torchrl_args, steps, work, env)
        ours = library_rates(our_args, work, {**os.environ})
    result = {
        "env": env_id,
        "steps_per_batch": steps,
        "torchrl_script": script.name,
        "torchrl": {k: round(v, 1) for k, v in torchrl.items()},
        "goexplore": {k: round(v, 1) for k, v in ours.items()},
        "collection_ratio": round(
            ours["collection_steps_per_second"] / torchrl["collection_steps_per_second"], 3
        ),
        "optimisation_ratio": round(
            ours["optimisation_steps_per_second"] / torchrl["optimisation_steps_per_second"], 3
        ),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
