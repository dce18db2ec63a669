"""Robustification's learning loop against pure compute: collection and optimisation as
fractions of the ceilings that the simulator and the networks alone set.

From a ``goexplore demos`` folder (Fetch, Montezuma's Revenge, the mazes) it builds the
run's ``Robustifier`` (the task's networks and settings, ``--num-envs`` envs, SIL actors)
and measures, in one process, one after the other:

* the raw env: the task's gymnasium env stepped alone with random actions (one core);
* the policy's forward alone at the collection batch size (envs + SIL actors), no grad;
* forward + backward + Adam alone on the optimisation's minibatches (the same rows, the
  same epochs and minibatches, the recurrent modules over whole rows): a policy-gradient
  term on the collected log-probabilities and a squared value error, nothing else;
* the library's collection and optimisation over ``--iterations`` batches, each batch's
  optimisation followed by the pure update on the same batch (the weights and the Adam
  state put back after it), so that the optimisation fraction is the median over batches
  of two rates measured side by side.

The collection ceiling is one env step plus its share of a batched forward,
``1 / (1 / raw + 1 / forward)`` env steps a second; the optimisation ceiling is the pure
update's rate in collected frames a second. ``collection_fraction_beside``: the median
over ``--collect-batches`` batches of each one's collection against the ceiling measured
again right before it (``--raw-steps-per-batch`` raw env steps and as many forward env
steps), two rates taken seconds apart rather than minutes, as the machine's speed
drifts. Beside it, ``*_in_situ``: the gymnasium steps timed inside the measured
collection (``SimulatorClock``), which cost what the visited states cost and include the
actions a restore replays, in place of the raw env's. Prints one JSON line; ``--profile``
prints the top functions of one collection and one optimisation to stderr (cProfile).

    python benchmarks/learning_ceiling.py --demos runs/fetch0-demos10 --num-envs 16 --sil-envs 2 \
        --minibatches 4
    python benchmarks/learning_ceiling.py --demos runs/mr-key --iterations 3
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import cProfile
import io
import json
import pstats
import statistics
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch
from robustify_throughput import RawEnv
from tensordict import TensorDictBase
from torchrl.modules import set_recurrent_mode

from torchrl_goexplore.learning import PPOConfig, stale_actor_keys
from torchrl_goexplore.learning.trainer import frozen_heap
from torchrl_goexplore.learning.update import compute_advantages
from torchrl_goexplore.robustify import Robustifier, RobustifyConfig, RobustifyTask
from torchrl_goexplore.robustify.demos import load_demos


def forward_steps_per_second(policy, step: TensorDictBase, repeats: int) -> float:
    """Env steps a second of the collection policy alone on one batched step."""
    with torch.no_grad():
        policy(step.clone())
        start = time.perf_counter()
        for _ in range(repeats):
            policy(step.clone())
    return step.numel() * repeats / (time.perf_counter() - start)


def pure_update_frames_per_second(
    trainer: Robustifier, batch: TensorDictBase, epochs: int, minibatches: int
) -> float:
    """Collected frames a second of bare forward + backward + Adam passes on the update's
    minibatches (training rows split, SIL rows joined to each)."""
    actor, critic, optimizer = trainer.actor, trainer.critic, trainer.optimizer
    num_envs = trainer.config.num_envs
    sil = torch.arange(num_envs, batch.shape[0])
    splits = np.array_split(np.arange(num_envs), minibatches)
    action = trainer.loss.tensor_keys.action
    start = time.perf_counter()
    with set_recurrent_mode(True):
        for _ in range(epochs):
            for rows in splits:
                td = batch[torch.cat([torch.as_tensor(rows), sil])].clone()
                log_prob = actor.get_dist(td).log_prob(td.get(action))
                value = critic(td).get("state_value")
                advantage = td.get("advantage").squeeze(-1)
                target = td.get("value_target")
                loss = -(log_prob * advantage).mean() + (value - target).pow(2).mean()
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
    return batch[:num_envs].numel() / (time.perf_counter() - start)


@contextmanager
def weights_put_back(trainer) -> Iterator[None]:
    """Runs the block, then gives the trainer's actor, critic and optimiser their state of
    before it (a pure update measured between two iterations leaves no trace)."""
    modules = (trainer.actor, trainer.critic, trainer.optimizer)
    states = [copy.deepcopy(m.state_dict()) for m in modules]
    try:
        yield
    finally:
        for module, state in zip(modules, states, strict=True):
            module.load_state_dict(state)


class BatchTap:
    """Keeps the last batch the trainer's ``collect`` returned."""

    def __init__(self, trainer) -> None:
        self.last: TensorDictBase | None = None
        collect = trainer.collect

        def tapped(*args, **kwargs):
            self.last = collect(*args, **kwargs)
            return self.last

        trainer.collect = tapped


class SimulatorClock:
    """Times every gymnasium ``step`` of the trainer's batched env during collection: what
    the simulator costs in the states the curriculum visits (demonstration starts, the
    object in the gripper), which random actions from the env's reset need not match, and
    how many simulator steps a collected frame takes (restores replay actions)."""

    def __init__(self, trainer: Robustifier) -> None:
        self.seconds, self.steps = 0.0, 0
        base = getattr(trainer.collector.env, "base_env", None)
        self.envs = list(getattr(base, "envs", []))
        for env in self.envs:
            env.step = self._timed(env.step)

    def _timed(self, step):
        def timed_step(action):
            start = time.perf_counter()
            try:
                return step(action)
            finally:
                self.seconds += time.perf_counter() - start
                self.steps += 1

        return timed_step


def ceiling_fields(
    raw: float,
    forward: float,
    collect: float,
    pure: list[float],
    optim: list[float],
    unit: str,
) -> dict[str, float]:
    """The rates, the collection ceiling ``1 / (1 / raw + 1 / forward)`` and the two
    fractions (``unit``: what the update's rates count, frames or steps). ``pure`` and
    ``optim`` hold one rate per batch, measured side by side: the update rates are their
    medians, the optimisation fraction the median of their per-batch ratios."""
    ceiling = 1.0 / (1.0 / raw + 1.0 / forward)
    ratios = [o / p for o, p in zip(optim, pure, strict=True)]
    return {
        "raw_env_steps_per_second": round(raw, 1),
        "forward_steps_per_second": round(forward, 1),
        "collection_ceiling": round(ceiling, 1),
        "collection_steps_per_second": round(collect, 1),
        "collection_fraction": round(collect / ceiling, 3),
        f"pure_update_{unit}_per_second": round(statistics.median(pure), 1),
        f"optimisation_{unit}_per_second": round(statistics.median(optim), 1),
        "optimisation_fraction": round(statistics.median(ratios), 3),
        "optimisation_fraction_per_batch": [round(r, 3) for r in ratios],
    }


def batch_ceiling(raw_env: RawEnv, raw_steps: int, policy, step: TensorDictBase) -> float:
    """The collection ceiling measured anew: ``raw_steps`` raw env steps and as many
    env steps of the policy's forward alone."""
    raw = raw_env.frames_per_second(raw_steps)
    forward = forward_steps_per_second(policy, step, max(1, raw_steps // step.numel()))
    return 1.0 / (1.0 / raw + 1.0 / forward)


def collection_beside_ceiling(
    trainer, raw_env: RawEnv, step: TensorDictBase, batches: int, raw_steps: int
) -> list[float]:
    """Collection as a fraction of the ceiling measured right before it, for each of
    ``batches`` batches collected one after the other (no update between them: the
    collection's work does not depend on the weights)."""
    fractions = []
    for _ in range(batches):
        ceiling = batch_ceiling(raw_env, raw_steps, trainer.policy, step)
        start = time.perf_counter()
        frames = trainer.collect(reuse=True).numel()
        fractions.append(frames / (time.perf_counter() - start) / ceiling)
    return fractions


def beside_fields(fractions: list[float]) -> dict[str, Any]:
    """Collection as a fraction of the ceiling measured right before each batch: the
    median and the per-batch values."""
    return {
        "collection_fraction_beside": round(statistics.median(fractions), 3),
        "collection_fraction_beside_per_batch": [round(f, 3) for f in fractions],
    }


def profile(fn, label: str, top: int = 15) -> None:
    """Runs ``fn`` under cProfile and prints its top functions (own time) to stderr."""
    prof = cProfile.Profile()
    prof.enable()
    fn()
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    print(f"---- {label} ----\n{out.getvalue()}", file=sys.stderr)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", required=True)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--sil-envs", type=int, default=1)
    parser.add_argument("--rollout-len", type=int, default=128)
    parser.add_argument("--epochs", type=int, default=4)
    parser.add_argument("--minibatches", type=int, default=1)
    parser.add_argument("--raw-steps", type=int, default=2000)
    parser.add_argument("--forward-repeats", type=int, default=200)
    parser.add_argument(
        "--collect-batches",
        type=int,
        default=8,
        help="batches collected, each right after the ceiling is measured again",
    )
    parser.add_argument(
        "--raw-steps-per-batch",
        type=int,
        default=1000,
        help="raw env steps (and as many forward env steps) right before each batch",
    )
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    demos, report = load_demos(args.demos)
    task = RobustifyTask.from_exploration_config(report["exploration"])
    config = RobustifyConfig(
        num_envs=args.num_envs,
        num_sil_envs=args.sil_envs,
        ppo=PPOConfig(
            rollout_len=args.rollout_len, epochs=args.epochs, minibatches=args.minibatches
        ),
    )
    trainer = Robustifier(task, demos, config)
    trainer.train(frames=trainer.frames_per_batch)  # warm-up: first resets, allocations
    # the setup's objects out of the garbage collector's walks, as the command line has them
    heap = contextlib.ExitStack()
    heap.enter_context(frozen_heap())

    raw_env = RawEnv(task)
    raw = raw_env.frames_per_second(args.raw_steps)
    batch = trainer.collect()
    step = batch[:, 0].select(*trainer.policy.in_keys, strict=False)
    forward = forward_steps_per_second(trainer.policy, step, args.forward_repeats)

    if args.profile:
        # the training loop's collection: the collector's own buffer, no copy
        profile(lambda: trainer.collect(reuse=True), "collection (one batch)")
        profile(lambda: trainer._optimise(trainer.collect(reuse=True)), "collection + optimisation")
    beside = collection_beside_ceiling(
        trainer, raw_env, step, args.collect_batches, args.raw_steps_per_batch
    )
    clock = SimulatorClock(trainer)
    tap = BatchTap(trainer)
    collect0, frames0 = trainer.collect_seconds, trainer.frames
    pure, optim = [], []
    for _ in range(args.iterations):
        optim0 = trainer.optim_seconds
        trainer.iteration()
        optim.append(tap.last.numel() / (trainer.optim_seconds - optim0))
        update_batch = tap.last.exclude(*stale_actor_keys(trainer.actor))
        compute_advantages(update_batch, trainer.loss, trainer.critic)
        with weights_put_back(trainer):
            pure.append(
                pure_update_frames_per_second(trainer, update_batch, args.epochs, args.minibatches)
            )
    frames = trainer.frames - frames0
    collect = frames / (trainer.collect_seconds - collect0)
    raw_env.close()
    trainer.close()
    heap.close()
    in_collection = {}
    if clock.steps:
        sim_seconds_per_frame = clock.seconds / frames
        in_collection = {
            "simulator_steps_per_frame": round(clock.steps / frames, 3),
            "simulator_steps_per_second_in_collection": round(clock.steps / clock.seconds, 1),
            # the same ceiling with the simulator's cost as measured inside collection
            "collection_ceiling_in_situ": round(1.0 / (sim_seconds_per_frame + 1.0 / forward), 1),
        }
        in_collection["collection_fraction_in_situ"] = round(
            collect / in_collection["collection_ceiling_in_situ"], 3
        )
    result = {
        "task": task.task,
        "env": task.env_id,
        "envs": args.num_envs + args.sil_envs,
        "rollout_len": args.rollout_len,
        "epochs": args.epochs,
        "minibatches": args.minibatches,
        "threads": args.threads,
        **ceiling_fields(raw, forward, collect, pure, optim, "frames"),
        **beside_fields(beside),
        **in_collection,
        "frames": frames,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
