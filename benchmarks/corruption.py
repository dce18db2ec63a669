"""Corrupted files are never used: flip bytes in every file of a demonstrations folder and
of each kind of checkpoint, and count how often the reader refuses naming the file.

``python benchmarks/corruption.py --trials 20`` builds a corridor demonstrations folder, a
short robustify run on it, a tiny policy-explore run and a short exploration run, then, for
every file of the demonstration buffer and of each run's current checkpoint and for each
trial, copies the folder, flips ``--bytes`` random bytes of that file (all of them for a
smaller file) and runs what reads it: ``load_demos`` (as ``robustify --demos`` does),
``goexplore evaluate`` (a robustify checkpoint; ``--goal best`` for a policy-explore one)
and the exploration checkpoint reader of ``goexplore demos`` / ``plot`` (which falls back
to the checkpoint before a damaged one: there the file is damaged in every kept
checkpoint). A trial counts as refused when the reader stops with one line that names the
damaged file and writes nothing.

Printed (one JSON line): per kind, the trials, the refusals and the files that were not
refused every time (must be none).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from torchrl_goexplore.cli import main as goexplore
from torchrl_goexplore.explore.run import exploration_checkpoint
from torchrl_goexplore.robustify.demos import load_demos
from torchrl_goexplore.runs import CheckpointError

sys.path.insert(0, str(Path(__file__).parent))
from kill_resume_learning import corridor_demos  # noqa: E402


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=20, help="damaged copies of each file")
    p.add_argument("--bytes", type=int, default=64, help="bytes flipped in each copy")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="working folder (a temporary one if not given)")
    args = p.parse_args(argv)
    if args.trials < 1 or args.bytes < 1:
        p.error("--trials and --bytes must be >= 1")
    return args


def _flip(file: Path, count: int, rng: np.random.Generator) -> None:
    data = bytearray(file.read_bytes())
    for i in rng.choice(len(data), size=min(count, len(data)), replace=False):
        data[i] ^= 0xFF
    file.write_bytes(bytes(data))


def _refused(read, damaged: Path) -> bool:
    try:
        read()
    except SystemExit as err:
        message = str(err)
        return "\n" not in message and (str(damaged) in message or damaged.name in message)
    return False


def _kinds(work: Path) -> dict[str, tuple[Path, list[Path], object]]:
    """kind -> (the folder to copy, its files to damage, the reader of a copy)."""
    demos = corridor_demos(work / "demos")
    small = ["--num-envs", "2", "--sil-envs", "1", "--rollout-len", "16"]
    rob = work / "rob"
    goexplore(["robustify", "--demos", str(demos), "--out", str(rob), "--frames", "64", *small])
    pe = work / "pe"
    tiny = ["--num-envs", "2", "--rollout-len", "16", "--hidden", "8", "--widths", "2,2,2"]
    game = ["--env", "ALE/MontezumaRevenge-v5", "--cells", "montezuma"]
    goexplore(["policy-explore", *game, "--frames", "512", "--out", str(pe), *tiny, "--quiet"])
    ex = work / "ex"
    cells = ["--cells-per-iteration", "10", "--steps", "20"]
    goexplore(["explore", *game, "--frames", "4000", "--out", str(ex), *cells])

    def read_exploration(copy: Path, tmp: Path) -> None:
        try:
            exploration_checkpoint(copy)
        except CheckpointError as err:
            raise SystemExit(str(err)) from None

    def current(run: Path) -> list[Path]:
        folder = (run / "checkpoint").resolve()
        return sorted(p for p in folder.iterdir() if p.name != "manifest.json")

    def evaluate(extra: list[str]):
        return lambda copy, tmp: goexplore(
            ["evaluate", "--checkpoint", str(copy), "--episodes", "1", "--out", str(tmp), *extra]
        )

    buffer = sorted(p for p in (demos / "buffer").rglob("*") if p.is_file())
    return {
        "demonstrations": (demos, [p for p in buffer if p.name != "manifest.json"], None),
        "robustify_checkpoint": (rob, current(rob), evaluate([])),
        "policy_explore_checkpoint": (pe, current(pe), evaluate(["--goal", "best"])),
        "exploration_checkpoint": (ex, current(ex), read_exploration),
    }


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    rng = np.random.default_rng(args.seed)
    work = Path(args.out or tempfile.mkdtemp(prefix="corruption_"))
    work.mkdir(parents=True, exist_ok=True)
    result: dict = {"benchmark": "corruption", "bytes": args.bytes}
    for kind, (folder, files, reader) in _kinds(work).items():
        trials = refused = 0
        missed: set[str] = set()
        for file in files:
            for t in range(args.trials):
                copy = work / "copy"
                shutil.rmtree(copy, ignore_errors=True)
                shutil.copytree(folder, copy, symlinks=True)
                damaged = copy / (file.resolve()).relative_to(folder.resolve())
                _flip(damaged, args.bytes, rng)
                if kind == "exploration_checkpoint":  # the fallbacks damaged alike
                    for other in (copy / "checkpoints").glob(f"*/{file.name}"):
                        if other != damaged:
                            _flip(other, args.bytes, rng)
                out = work / f"read-{kind}-{t}"
                if reader is None:
                    ok = _refused(lambda c=copy: load_demos(c), damaged)
                else:
                    ok = _refused(lambda c=copy, o=out, r=reader: r(c, o), damaged)
                ok = ok and not out.exists()  # nothing written from a damaged input
                trials += 1
                refused += int(ok)
                if not ok:
                    missed.add(file.name)
        result[kind] = {"files": len(files), "trials": trials, "refused": refused}
        result[kind]["not_always_refused"] = sorted(missed)
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
