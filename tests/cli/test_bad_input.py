"""The bad-input matrix: every case of the reliability issue, for every command.

Each case asserts the exit (argparse's 2, or a ``SystemExit`` with a message), one line that
names the option or the file, no traceback (nothing but ``SystemExit`` leaves ``main``) and
every file that was there before byte-identical afterwards.
"""

from __future__ import annotations

import hashlib
import re
import shutil
from pathlib import Path

import pytest
import torch

from torchrl_goexplore.cli import main

CORRIDOR = ["--env", "corridor", "--cells", "corridor"]
UMAZE = ["--env", "PointMaze_UMaze-v3", "--cells", "maze"]
FRAMES = ["--frames", "1000"]
SMALL_LEARNER = ["--num-envs", "2", "--sil-envs", "1", "--rollout-len", "16"]


def _digests(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.is_symlink() and not p.name.endswith(".lock")
    }


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    """One folder of each kind: exploration, demonstrations, robustify, policy-explore."""
    root = tmp_path_factory.mktemp("bad-input")
    explore = ["explore", *CORRIDOR, "--frames", "3000", "--seed", "0"]
    assert main([*explore, "--out", str(root / "explore")]) == 0
    assert main(["demos", "--archive", str(root / "explore"), "--out", str(root / "demos")]) == 0
    robustify = ["robustify", "--demos", str(root / "demos"), "--frames", "32"]
    assert main([*robustify, *SMALL_LEARNER, "--out", str(root / "robustify")]) == 0
    policy = ["policy-explore", *UMAZE, "--frames", "128", "--num-envs", "2", "--sil-envs", "1"]
    assert main([*policy, "--rollout-len", "32", "--quiet", "--out", str(root / "policy")]) == 0
    (root / "a-file.txt").write_text("the user's file")
    return root


@pytest.fixture
def work(runs, tmp_path) -> Path:
    """A copy of the runs for a case to damage or write beside."""
    shutil.copytree(runs, tmp_path / "w", symlinks=True)
    return tmp_path / "w"


def refused(argv: list[str], match: str, folder: Path, capsys) -> str:
    """Runs ``argv`` and returns its one-line refusal, checking that ``folder`` is unchanged."""
    before = _digests(folder)
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    code = exit_info.value.code
    err = capsys.readouterr().err
    message = err.strip() if code == 2 else str(code)
    assert code not in (0, None), f"{argv} exited 0"
    assert "Traceback" not in err
    assert len(message.splitlines()) == 1, f"not one line: {message!r}"
    assert re.search(match, message), f"{match!r} not in {message!r}"
    assert _digests(folder) == before
    return message


def _cases(root: Path) -> dict[str, tuple[list[str], str]]:
    """Every case: (argv, a pattern the one line must match)."""
    out = str(root / "new")
    explore = ["explore", *CORRIDOR, "--frames", "1000", "--out", out]
    robustify = ["robustify", "--demos", str(root / "demos"), "--frames", "32", "--out", out]
    policy = ["policy-explore", *UMAZE, "--frames", "128", "--out", out]
    video = ["video", "--out", str(root / "v.gif")]
    return {
        # explore
        "explore unknown env": (
            [
                "explore",
                "--env",
                "ALE/NoSuchGame-v5",
                "--cells",
                "downscaled",
                *FRAMES,
                "--out",
                out,
            ],
            "--env.*NoSuchGame",
        ),
        "explore --minutes 0": ([*explore, "--minutes", "0"], "--minutes"),
        "explore montezuma cells on Pong": (
            ["explore", "--env", "ALE/Pong-v5", "--cells", "montezuma", *FRAMES, "--out", out],
            "--cells montezuma.*Pong",
        ),
        "explore fetch cells on Pong": (
            ["explore", "--env", "ALE/Pong-v5", "--cells", "fetch", *FRAMES, "--out", out],
            "--cells fetch.*Pong",
        ),
        "explore --seed -1": ([*explore, "--seed", "-1"], "--seed"),
        "explore --steps -3": ([*explore, "--steps", "-3"], "--steps"),
        "explore --steps 0": ([*explore, "--steps", "0"], "--steps"),
        "explore --max-cells 0": ([*explore, "--max-cells", "0"], "--max-cells"),
        "explore --checkpoint-seconds -1": (
            [*explore, "--checkpoint-seconds", "-1"],
            "--checkpoint-seconds",
        ),
        "explore --cells-per-iteration 0": (
            [*explore, "--cells-per-iteration", "0"],
            "--cells-per-iteration",
        ),
        "explore --log-every 0": ([*explore, "--log-every", "0"], "--log-every"),
        "explore more workers than cells": (
            [*explore, "--workers", "5", "--cells-per-iteration", "4"],
            "--workers.*--cells-per-iteration",
        ),
        "explore --workers 0": ([*explore, "--workers", "0"], "--workers"),
        "explore --out is a file": (
            ["explore", *CORRIDOR, *FRAMES, "--out", str(root / "a-file.txt")],
            "a-file.txt.*not a folder",
        ),
        "explore --resume a file": (["explore", "--resume", str(root / "a-file.txt")], "a-file"),
        # demos
        "demos --count 0": (
            ["demos", "--archive", str(root / "explore"), "--out", out, "--count", "0"],
            "--count",
        ),
        "demos --gamma 2": (
            ["demos", "--archive", str(root / "explore"), "--out", out, "--gamma", "2"],
            "--gamma",
        ),
        "demos --snapshot-every 0": (
            ["demos", "--archive", str(root / "explore"), "--out", out, "--snapshot-every", "0"],
            "--snapshot-every",
        ),
        "demos --snapshot-every above a demonstration's length": (
            ["demos", "--archive", str(root / "explore"), "--out", out, "--snapshot-every", "999"],
            "fewer than snapshot_every=999.*--snapshot-every 999",
        ),
        "demos --archive missing": (
            ["demos", "--archive", str(root / "nothing"), "--out", out],
            "nothing",
        ),
        "demos --out is a file": (
            ["demos", "--archive", str(root / "explore"), "--out", str(root / "a-file.txt")],
            "a-file.txt.*not a folder",
        ),
        # robustify
        "robustify --num-envs 0": ([*robustify, "--num-envs", "0"], "--num-envs"),
        "robustify --minibatches 99": (
            [*robustify, *SMALL_LEARNER, "--minibatches", "99"],
            "minibatches .*must be <= num_envs",
        ),
        "robustify --widths a,b": ([*robustify, "--widths", "a,b"], "--widths"),
        "robustify --lr -1": ([*robustify, "--lr", "-1"], "--lr"),
        "robustify --gamma other than the demos'": (
            [*robustify, "--gamma", "0.5"],
            r"--gamma 0\.5 differs.*demonstrations.*--gamma 0\.99",
        ),
        "robustify --seed -1": ([*robustify, "--seed", "-1"], "--seed"),
        "robustify --workers 64": (
            [*robustify, *SMALL_LEARNER, "--workers", "64"],
            "workers must be <= 3",
        ),
        "robustify --minutes -1": ([*robustify, "--minutes", "-1"], "--minutes"),
        "robustify --demos is a file": (
            ["robustify", "--demos", str(root / "a-file.txt"), *FRAMES, "--out", out],
            "a-file.txt is a file, not a `goexplore demos` folder",
        ),
        "robustify --out is a file": (
            [
                "robustify",
                "--demos",
                str(root / "demos"),
                *FRAMES,
                "--out",
                str(root / "a-file.txt"),
            ],
            "a-file.txt.*not a folder",
        ),
        # evaluate
        "evaluate --episodes 0": (
            ["evaluate", "--checkpoint", str(root / "robustify"), "--episodes", "0", "--out", out],
            "--episodes",
        ),
        "evaluate --out is a file": (
            [
                "evaluate",
                "--checkpoint",
                str(root / "robustify"),
                "--out",
                str(root / "a-file.txt"),
            ],
            "a-file.txt.*not a folder",
        ),
        "evaluate an exploration run": (
            ["evaluate", "--checkpoint", str(root / "explore"), "--out", out],
            "explore",
        ),
        # policy-explore
        "policy-explore --seed -1": ([*policy, "--seed", "-1"], "--seed"),
        "policy-explore --workers -1": ([*policy, "--workers", "-1"], "--workers"),
        "policy-explore --minutes 0": ([*policy, "--minutes", "0"], "--minutes"),
        "policy-explore --out is a file": (
            ["policy-explore", *UMAZE, *FRAMES, "--out", str(root / "a-file.txt")],
            "a-file.txt.*not a folder",
        ),
        # video
        "video of a policy-explore run": (
            [*video[:1], str(root / "policy"), *video[1:]],
            "policy-explore",
        ),
        "video --cell abc": (
            [*video[:1], str(root / "explore"), *video[1:], "--cell", "abc"],
            "--cell",
        ),
        "video --fps 0": ([*video, "--fps", "0"], "--fps"),
        "video --episodes 0": (
            [*video, "--checkpoint", str(root / "robustify"), "--episodes", "0"],
            "--episodes",
        ),
        "video --max-steps 0": (
            [*video, "--checkpoint", str(root / "robustify"), "--max-steps", "0"],
            "--max-steps",
        ),
        "video --out is a folder": (
            ["video", str(root / "explore"), "--out", str(root / "demos")],
            "--out.*demos",
        ),
        "video of a missing run": ([*video[:1], str(root / "nothing"), *video[1:]], "nothing"),
        "video of a file": ([*video[:1], str(root / "a-file.txt"), *video[1:]], "a-file.txt"),
        # report
        "report --out a folder": (
            ["report", str(root / "explore"), "--out", str(root / "demos")],
            "--out.*demos",
        ),
        "report --out an existing file": (
            ["report", str(root / "explore"), "--out", str(root / "a-file.txt")],
            "a-file.txt exists: replace it with --overwrite",
        ),
        "video --out an existing file": (
            ["video", str(root / "explore"), "--out", str(root / "a-file.txt")],
            "a-file.txt exists: replace it with --overwrite",
        ),
        "demos --archive is a file": (
            ["demos", "--archive", str(root / "a-file.txt"), "--out", out],
            "a-file.txt is a file, not an exploration run's folder",
        ),
        "report of a missing run": (["report", str(root / "nothing")], "nothing"),
        "report of a file": (["report", str(root / "a-file.txt")], "a-file.txt"),
    }


CASES = sorted(_cases(Path("/x")))


@pytest.mark.parametrize("case", CASES)
def test_bad_input_is_one_line_and_changes_nothing(case, work, capsys):
    argv, match = _cases(work)[case]
    refused(argv, match, work, capsys)
    assert not (work / "new").exists()


def _flip(path: Path, offset: int = 100) -> None:
    data = bytearray(path.read_bytes())
    for i in range(offset, min(offset + 64, len(data))):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def _checkpoint_file(run: Path) -> Path:
    return (run / "checkpoint" / "checkpoint.pt").resolve()


@pytest.mark.parametrize("damage", ["truncated", "empty", "foreign", "flipped"])
def test_video_refuses_a_damaged_checkpoint_by_name(damage, work, capsys):
    target = _checkpoint_file(work / "robustify")
    if damage == "truncated":
        target.write_bytes(target.read_bytes()[: target.stat().st_size // 2])
    elif damage == "empty":
        target.write_bytes(b"")
    elif damage == "foreign":
        torch.save({"model": torch.zeros(3)}, target)
    else:
        _flip(target)
    argv = ["video", "--checkpoint", str(work / "robustify"), "--out", str(work / "v.gif")]
    refused(argv, "checkpoint", work, capsys)


@pytest.mark.parametrize(
    "name", ["action.memmap", "returns.memmap", "sim_chunk.memmap", "observation.memmap"]
)
def test_damaged_demonstrations_are_refused_by_robustify_and_video(name, work, capsys):
    files = [p for p in (work / "demos").rglob(name) if p.is_file()]
    if not files:
        pytest.skip(f"this buffer has no {name}")
    _flip(files[0], 0)
    robustify = ["robustify", "--demos", str(work / "demos"), *FRAMES, "--out", str(work / "new")]
    refused(robustify, name.split(".")[0], work, capsys)
    refused(
        ["video", str(work / "demos"), "--out", str(work / "v.gif")],
        name.split(".")[0],
        work,
        capsys,
    )


@pytest.mark.parametrize(
    ("run", "name"),
    [("explore", "summary.json"), ("explore", "collector.json"), ("demos", "report.json"),
     ("robustify", "summary.json"), ("policy", "summary.json")],
)  # fmt: skip
def test_a_damaged_json_is_refused_naming_the_file(run, name, work, capsys):
    found = [p for p in (work / run).rglob(name) if p.is_file() and not p.is_symlink()]
    assert found, f"no {name} in {run}"
    for path in found:
        path.write_text("{not json")
    refused(["report", str(work / run), "--out", str(work / "r.html")], name, work, capsys)
    if name in ("collector.json", "report.json"):  # what a video reads of a run
        refused([("video"), str(work / run), "--out", str(work / "v.gif")], name, work, capsys)


@pytest.mark.parametrize("command", ["explore", "robustify", "policy-explore"])
def test_an_unreachable_ray_address_is_one_line_and_writes_no_run(command, work, capsys):
    pytest.importorskip("ray")
    out = work / "ray-run"
    argv = {
        "explore": ["explore", *CORRIDOR],
        "robustify": ["robustify", "--demos", str(work / "demos"), *SMALL_LEARNER],
        "policy-explore": ["policy-explore", *UMAZE, "--num-envs", "2", "--sil-envs", "1"],
    }[command]
    argv += [*FRAMES, "--workers", "2", "--backend", "ray", "--address", "ray://127.0.0.1:9"]
    refused([*argv, "--out", str(out)], "--address ray://127.0.0.1:9: cannot reach", work, capsys)
    assert not out.exists()  # so a retry with the same --out is not refused as a run
