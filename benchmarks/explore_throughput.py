"""Exploration throughput: GoExploreCollector against a plain Python loop over one ALE.

Both do the same work on the same game: pick start cells by count weight, restore each,
act with repeated random actions (frame skip 4) for up to 100 steps or the episode's end,
read the RAM cell, and clone the state where a cell is new or better. Prints one JSON line.

The weight is the collector's default selection rule (``SelectionWeights()``: ``1 /
sqrt(seen + 1)``, ``seen`` the rollouts that reached the cell), which the plain loop
computes in numpy itself. The two draw their actions from different generators (numpy's
and torch's), so their archives differ as two seeds of one loop do: after 200,000 frames
the plain loop's seeds 0 and 1 had 93 and 130 cells, the collector's seed 0 127.

The machine's speed drifts by more than the gap between the two over a minute, so the two
run in ``--rounds`` alternating rounds (plain loop first in odd rounds, the collector first
in even ones), each from a fresh start; ``ratio`` is the median of the rounds' ratios and
``pooled_ratio`` the ratio of all rounds' frames over all rounds' seconds. With
``--vary-seed`` round ``r`` explores seed ``--seed + r`` in both loops, so that the
comparison is not that of one pair of archives (and of the emulator's cost in the states
each visits).

With one worker (the collector then steps its envs in this process) every emulator step of
both loops is timed (``EmulatorClock``): each loop's microseconds a step in the emulator
and outside it. The two explore different archives, and an emulator step costs what its
state costs (430-560 microseconds on Montezuma's Revenge here), so the rates' ratio moves
with the archives as much as with the library's own work; ``ratio_at_equal_emulator_cost``
(median over rounds) is the collector's rate against the plain loop's had both paid the
plain loop's emulator cost a step: ``(emu + other_plain) / (emu + other_collector)``.

With ``--replay`` (one worker) each round also replays the collector's own rollouts in a
plain loop (``replay_loop``: the same start states and actions, the same RAM cells and
archive rule, no TorchRL): the same emulator work, so ``replay_ratio`` (the collector's
rate over the replay's, median over rounds) is the library's cost alone.

With ``--scaling`` the rounds compare the collector with ``--workers`` workers (on
``--backend``) against one worker in this process instead of the plain loop, same seed in a
round, the order alternating; ``scaling`` is the median of the rounds' rate ratios and
``pooled_scaling`` that of their pooled rates. One worker and two explore different
archives from the same seed (the workers' draws differ), so with ``--vary-seed`` the
figure is not that of one pair of archives.

    python benchmarks/explore_throughput.py --env ALE/MontezumaRevenge-v5 --frames 400000 \
        --workers 1 --rounds 3
    python benchmarks/explore_throughput.py --frames 1200000 --workers 2 --backend ray \
        --scaling --vary-seed --rounds 4
"""

from __future__ import annotations

import argparse
import json
import statistics
import struct
import time

import ale_py
import ale_py.env
import numpy as np

from torchrl_goexplore.envs import AtariExploreEnvFactory
from torchrl_goexplore.envs.snapshot import decode_snapshot
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.explore.kernel import ExplorationKernel
from torchrl_goexplore.tasks.montezuma import MontezumaCells
from torchrl_goexplore.tasks.pitfall import PitfallCells


class EmulatorClock:
    """Times every ``step`` of the ALE gymnasium env made in this process while active."""

    def __init__(self) -> None:
        self.seconds, self.steps = 0.0, 0

    def __enter__(self) -> EmulatorClock:
        self._step = step = ale_py.env.AtariEnv.step
        clock = self

        def timed_step(env, action):
            start = time.perf_counter()
            try:
                return step(env, action)
            finally:
                clock.seconds += time.perf_counter() - start
                clock.steps += 1

        ale_py.env.AtariEnv.step = timed_step
        return self

    def __exit__(self, *exc) -> None:
        ale_py.env.AtariEnv.step = self._step

    def split(self, seconds: float) -> dict[str, float]:
        """Microseconds a step in the emulator and outside it, of a loop of ``seconds``."""
        if not self.steps:
            return {}
        return {
            "emulator_us_per_step": round(self.seconds / self.steps * 1e6, 2),
            "other_us_per_step": round((seconds - self.seconds) / self.steps * 1e6, 2),
        }


class RolloutRecorder:
    """Records the rollouts of the exploration kernels run in this process while active:
    each turn's start snapshots and actions, and how many steps each rollout took."""

    def __init__(self) -> None:
        self.turns: list[tuple[list[bytes], np.ndarray, np.ndarray]] = []

    def __enter__(self) -> RolloutRecorder:
        self._run_turn = run_turn = ExplorationKernel._run_turn
        recorder = self

        def recorded(kernel, snapshots, *args, **kwargs):
            out = run_turn(kernel, snapshots, *args, **kwargs)
            recorder.turns.append((list(snapshots), out["actions"], out["valid"].sum(1)))
            return out

        ExplorationKernel._run_turn = recorded
        return self

    def __exit__(self, *exc) -> None:
        ExplorationKernel._run_turn = self._run_turn

    def rollouts(self) -> list[tuple[ale_py.ALEState | None, np.ndarray]]:
        """``(start state, actions)`` of every rollout in order (``None``: the reset)."""
        out = []
        for snapshots, actions, steps in self.turns:
            for snapshot, acts, n in zip(snapshots, actions, steps, strict=True):
                out.append((_ale_state(snapshot), acts[: int(n)].astype(np.int64).tolist()))
        return out


def _ale_state(snapshot: bytes) -> ale_py.ALEState | None:
    raw = np.frombuffer(snapshot, dtype=np.uint8)
    if not raw.any():
        return None
    payload = decode_snapshot(raw)
    (n,) = struct.unpack_from("<I", payload)
    return ale_py.ALEState(payload[4 : 4 + n])


def replay_loop(env_id: str, rollouts: list, seed: int, x_repeat: int) -> dict:
    """:func:`plain_loop`'s work on given rollouts: restore each start state, step its
    actions, read the RAM cell, keep a new or better cell's state."""
    env = AtariExploreEnvFactory(env_id)()
    ale = env.unwrapped.ale
    env.reset(seed=seed)
    reset_state = ale.cloneState()
    archive: dict = {}
    done_frames = 0
    t0 = time.perf_counter()
    for state, actions in rollouts:
        ale.restoreState(reset_state if state is None else state)
        score, length = 0.0, 0
        for action in actions:
            _, r, term, trunc, _ = env.step(action)
            done_frames += 4
            score += r
            length += 1
            if term or trunc:
                break
            cell = ram_cell(ale.getRAM(), env_id, x_repeat)
            entry = archive.get(cell)
            if entry is None or score > entry[1] or (score == entry[1] and length < entry[2]):
                archive[cell] = [ale.cloneState(), score, length]
    return loop_result(done_frames, time.perf_counter() - t0, len(archive))


def loop_result(frames: int, seconds: float, cells: int) -> dict:
    """One loop's frames, seconds, rate and archive size."""
    return {
        "frames": frames,
        "seconds": seconds,
        "frames_per_second": frames / seconds,
        "cells": cells,
    }


def ram_cell(ram: np.ndarray, game: str, x_repeat: int) -> tuple[int, ...]:
    if "Pitfall" in game:
        return (int(ram[1]), int(ram[97]) // 16, int(ram[105]) // 16)
    keys = bin(int(ram[65]) & 0x0E).count("1")
    x = int(ram[42]) * x_repeat // 16
    return (int(ram[57]), int(ram[3]), keys, x, int(ram[43]) // 16)


def plain_loop(
    env_id: str, frames: int, seed: int, x_repeat: int, cells_per_iteration: int = 100
) -> dict:
    """The reference: one ALE instance, no TorchRL, no tensordicts."""
    env = AtariExploreEnvFactory(env_id)()
    ale = env.unwrapped.ale
    rng = np.random.default_rng(seed)
    n_actions = env.action_space.n
    env.reset(seed=seed)
    start = ale.cloneState()
    # cell -> [state, score, length, seen]
    archive = {ram_cell(ale.getRAM(), env_id, x_repeat): [start, 0.0, 0, 0]}
    done_best = None
    done_frames = 0
    t0 = time.perf_counter()
    while done_frames < frames:
        keys = list(archive)
        seen = np.array([archive[k][3] for k in keys], dtype=np.float64)
        w = 1.0 / np.sqrt(seen + 1.0)
        chosen = rng.choice(len(keys), size=cells_per_iteration, p=w / w.sum())
        for c in chosen:
            state, score, length, _ = archive[keys[c]]
            ale.restoreState(state)
            action = int(rng.integers(n_actions))
            visited = set()
            for _ in range(100):
                if rng.random() >= 0.95:
                    action = int(rng.integers(n_actions))
                _, r, term, trunc, _ = env.step(action)
                done_frames += 4
                score += r
                length += 1
                if term or trunc:
                    if done_best is None or score > done_best:
                        done_best = score
                    break
                cell = ram_cell(ale.getRAM(), env_id, x_repeat)
                entry = archive.get(cell)
                if entry is None or score > entry[1] or (score == entry[1] and length < entry[2]):
                    archive[cell] = [
                        ale.cloneState(),
                        score,
                        length,
                        0 if entry is None else entry[3],
                    ]
                if cell not in visited:
                    visited.add(cell)
                    archive[cell][3] += 1
    return loop_result(done_frames, time.perf_counter() - t0, len(archive))


def collector_run(
    env_id: str, frames: int, seed: int, workers: int, x_repeat: int, backend: str = "process"
) -> dict:
    cells = PitfallCells() if "Pitfall" in env_id else MontezumaCells(x_repeat=x_repeat)
    collector = GoExploreCollector(
        AtariExploreEnvFactory(env_id),
        cell_repr=cells,
        frames_per_batch=10000,
        steps=100,
        total_frames=frames,
        num_workers=workers,
        seed=seed,
        backend=backend,
    )
    t0 = time.perf_counter()
    for _ in collector:
        pass
    seconds = time.perf_counter() - t0
    stats = collector.stats()
    collector.close()
    return loop_result(collector.frames, seconds, stats["cells"])


def scaling(args: argparse.Namespace) -> dict:
    """Rounds of one in-process worker against ``args.workers`` workers (alternating)."""
    names = {"one_worker": 1, "workers": args.workers}
    rounds = []
    for index in range(args.rounds):
        seed = args.seed + index if args.vary_seed else args.seed
        runs: dict = {"seed": seed}
        order = list(names) if index % 2 == 0 else list(reversed(names))
        for name in order:
            backend = args.backend if names[name] > 1 else "process"
            runs[name] = collector_run(
                args.env, args.frames, seed, names[name], args.x_repeat, backend
            )
        runs["ratio"] = (
            runs["workers"]["frames_per_second"] / runs["one_worker"]["frames_per_second"]
        )
        rounds.append(runs)
    pooled = {
        name: sum(r[name]["frames"] for r in rounds) / sum(r[name]["seconds"] for r in rounds)
        for name in names
    }
    return {
        "env": args.env,
        "workers": args.workers,
        "backend": args.backend,
        "frames_requested": args.frames,
        "x_repeat": args.x_repeat,
        "rounds": rounds,
        "scaling": statistics.median(r["ratio"] for r in rounds),
        "pooled_scaling": pooled["workers"] / pooled["one_worker"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ALE/MontezumaRevenge-v5")
    parser.add_argument("--frames", type=int, default=400_000)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-plain", action="store_true")
    parser.add_argument(
        "--rounds", type=int, default=3, help="alternating rounds of the two (median ratio)"
    )
    parser.add_argument(
        "--vary-seed",
        action="store_true",
        help="round r explores with seed --seed + r (both loops): the two loops' archives "
        "differ for any one seed, and so does the emulator's cost in the states they visit",
    )
    parser.add_argument(
        "--backend", choices=("process", "ray"), default="process", help="where workers run"
    )
    parser.add_argument(
        "--replay",
        action="store_true",
        help="also replay the collector's rollouts in a plain loop (one worker)",
    )
    parser.add_argument(
        "--x-repeat", type=int, default=2, help="Montezuma cells' x stretch (the default 2)"
    )
    parser.add_argument(
        "--scaling",
        action="store_true",
        help="compare --workers workers with one in-process worker instead of the plain loop",
    )
    args = parser.parse_args()
    if args.rounds < 1:
        raise SystemExit(f"--rounds must be >= 1, got {args.rounds}")
    if args.scaling:
        if args.workers < 2:
            raise SystemExit(f"--scaling needs --workers >= 2, got {args.workers}")
        print(json.dumps(scaling(args)))
        return
    result = {
        "env": args.env,
        "workers": args.workers,
        "backend": args.backend,
        "frames_requested": args.frames,
        "x_repeat": args.x_repeat,
        "rounds": [],
    }
    for index in range(args.rounds):
        runs: dict = {"seed": args.seed + index if args.vary_seed else args.seed}
        order = ("plain_loop", "collector") if index % 2 == 0 else ("collector", "plain_loop")
        for name in order:
            if name == "plain_loop" and args.skip_plain:
                continue
            with EmulatorClock() as clock, RolloutRecorder() as recorder:
                if name == "plain_loop":
                    runs[name] = plain_loop(args.env, args.frames, runs["seed"], args.x_repeat)
                else:
                    runs[name] = collector_run(
                        args.env,
                        args.frames,
                        runs["seed"],
                        args.workers,
                        args.x_repeat,
                        args.backend,
                    )
            runs[name].update(clock.split(runs[name]["seconds"]))
            if name == "collector" and args.replay:
                if not recorder.turns:
                    raise SystemExit("--replay needs --workers 1 (rollouts run in-process)")
                rollouts = recorder.rollouts()
                recorder.turns.clear()
                runs["replay"] = replay_loop(args.env, rollouts, runs["seed"], args.x_repeat)
                runs["replay_ratio"] = (
                    runs["collector"]["frames_per_second"] / runs["replay"]["frames_per_second"]
                )
        if not args.skip_plain:
            rate = {k: runs[k]["frames_per_second"] for k in ("plain_loop", "collector")}
            runs["ratio"] = rate["collector"] / rate["plain_loop"]
            plain, ours = runs["plain_loop"], runs["collector"]
            if "other_us_per_step" in ours:
                emu = plain["emulator_us_per_step"]
                runs["ratio_at_equal_emulator_cost"] = (emu + plain["other_us_per_step"]) / (
                    emu + ours["other_us_per_step"]
                )
        result["rounds"].append(runs)
    for name in ("plain_loop", "collector"):
        rates = [r[name]["frames_per_second"] for r in result["rounds"] if name in r]
        if rates:
            cells = [r[name]["cells"] for r in result["rounds"] if name in r]
            result[name] = {"frames_per_second": statistics.median(rates), "cells": cells}
    if not args.skip_plain:
        result["ratio"] = statistics.median(r["ratio"] for r in result["rounds"])
        # every round's frames over every round's seconds, per loop
        pooled = {
            name: sum(r[name]["frames"] for r in result["rounds"])
            / sum(r[name]["seconds"] for r in result["rounds"])
            for name in ("plain_loop", "collector")
        }
        result["pooled_ratio"] = pooled["collector"] / pooled["plain_loop"]
        replays = [r["replay_ratio"] for r in result["rounds"] if "replay_ratio" in r]
        if replays:
            result["replay_ratio"] = statistics.median(replays)
        equal = [
            r["ratio_at_equal_emulator_cost"]
            for r in result["rounds"]
            if "ratio_at_equal_emulator_cost" in r
        ]
        if equal:
            result["ratio_at_equal_emulator_cost"] = statistics.median(equal)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
