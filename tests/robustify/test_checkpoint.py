"""Refusal matrix: broken checkpoints and demonstration folders stop with one line naming
the file; nothing loaded from them runs code; env workers receive only what they read."""

import json
import pathlib
import pickle
import shutil

import numpy as np
import pytest
import torch
from torch import nn

from torchrl_goexplore.cli import main
from torchrl_goexplore.data import ArchiveTrajectory, DemoBuffer, replay_demonstration
from torchrl_goexplore.envs.toy import CodeCorridorEnv
from torchrl_goexplore.robustify.demos import load_demos


class _RunsCode:
    """Unpickling it creates ``marker``: the proof that a load ran code from the file."""

    def __init__(self, marker):
        self.marker = pathlib.Path(marker)

    def __reduce__(self):
        return (pathlib.Path.touch, (self.marker,))


def _demo(length=5, drop=()):
    env_fn = lambda: CodeCorridorEnv(length=length)  # noqa: E731
    rewards = np.zeros(length)
    rewards[-1] = 1.0
    demo = replay_demonstration(
        env_fn, ArchiveTrajectory(env_fn().code.copy(), rewards, 1.0), snapshot_every=1
    )
    return demo.exclude(*drop)


def _demos_folder(folder, demo):
    buffer = DemoBuffer(len(demo), scratch_dir=folder / "scratch")
    buffer.add_demo(demo, "corridor")
    buffer.save(folder / "buffer")
    report = {"exploration": {"env": "corridor", "cells": "corridor", "corridor": {"length": 5}}}
    (folder / "report.json").write_text(json.dumps(report))
    return folder


@pytest.fixture(scope="module")
def demos_dir(tmp_path_factory):
    return _demos_folder(tmp_path_factory.mktemp("demos"), _demo())


@pytest.fixture(scope="module")
def run_dir(demos_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "rob"
    argv = ["robustify", "--demos", str(demos_dir), "--out", str(out), "--frames", "48"]
    assert main(argv + ["--num-envs", "2", "--sil-envs", "1", "--rollout-len", "16"]) == 0
    return out


def _one_line_naming(err, path):
    message = str(err.value)
    assert "\n" not in message and "Traceback" not in message, message
    assert str(path) in message, message
    return message


def _state(run_dir):
    return torch.load(run_dir / "checkpoint.pt", weights_only=True)


def _break_checkpoint(case, file, marker):
    data = file.read_bytes()
    if case == "missing":
        file.unlink()
    elif case == "empty":
        file.write_bytes(b"")
    elif case == "truncated":
        file.write_bytes(data[: len(data) // 2])
    elif case == "flipped_bytes":  # inside the tensor records: torch.load alone accepts it
        flipped = bytearray(data)
        for i in range(len(data) // 2, len(data) // 2 + 64):
            flipped[i] ^= 0xFF
        file.write_bytes(bytes(flipped))
    elif case == "garbage":
        file.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, np.uint8).tobytes())
    elif case == "foreign_pickle":
        state = torch.load(file, weights_only=True)
        state["task"] = _RunsCode(marker)
        torch.save(state, file)
    elif case == "foreign_model":
        torch.save(nn.Linear(3, 2).state_dict(), file)
    elif case == "missing_entries":
        state = torch.load(file, weights_only=True)
        del state["actor"], state["curriculum"]
        torch.save(state, file)
    elif case == "foreign_task":
        state = torch.load(file, weights_only=True)
        state["task"] = {"task": "chess", "env_id": "chess-v0"}
        torch.save(state, file)
    else:
        raise AssertionError(case)


CHECKPOINT_CASES = [
    "missing",
    "empty",
    "truncated",
    "flipped_bytes",
    "garbage",
    "foreign_pickle",
    "foreign_model",
    "missing_entries",
    "foreign_task",
]


@pytest.mark.parametrize("command", ["evaluate", "evaluate_file", "resume"])
@pytest.mark.parametrize("case", CHECKPOINT_CASES)
def test_broken_checkpoints_are_refused_in_one_line(case, command, run_dir, tmp_path):
    run = tmp_path / "rob"
    shutil.copytree(run_dir, run, symlinks=True)
    marker = tmp_path / "code-ran"
    if command == "evaluate_file":  # a checkpoint file of its own: its contents are checked
        (tmp_path / "bare").mkdir()
        file = tmp_path / "bare" / "checkpoint.pt"
        shutil.copy(run / "checkpoint.pt", file)
        _break_checkpoint(case, file, marker)
        checkpoint = file.parent
    else:  # a run's checkpoints: their manifests find the damage first
        kept = sorted((run / "checkpoints").glob("*/checkpoint.pt"))
        for each in kept if command == "resume" else kept[-1:]:
            _break_checkpoint(case, each, marker)
        file, checkpoint = kept[-1], run
    if command == "resume":
        argv = ["robustify", "--resume", str(run), "--frames", "16"]
    else:
        out = str(tmp_path / "eval")
        argv = ["evaluate", "--checkpoint", str(checkpoint), "--episodes", "2", "--out", out]
    with pytest.raises(SystemExit) as err:
        main(argv)
    message = str(err.value)
    assert "\n" not in message and "Traceback" not in message, message
    assert str(file) in message or str(run / "checkpoint.pt") in message, message
    assert not marker.exists()  # nothing in the file ran
    assert not (tmp_path / "eval").exists()


def test_a_damaged_current_checkpoint_resumes_from_the_one_before(run_dir, tmp_path, capsys):
    run = tmp_path / "rob"
    shutil.copytree(run_dir, run, symlinks=True)
    current = (run / "checkpoint.pt").resolve()
    _break_checkpoint("flipped_bytes", current, tmp_path / "code-ran")
    assert main(["robustify", "--resume", str(run), "--frames", "16"]) == 0
    assert "resuming from the previous checkpoint" in capsys.readouterr().err


def test_checkpoints_hold_only_plain_contents(run_dir):
    state = torch.load(run_dir / "checkpoint.pt", weights_only=True)  # would raise otherwise
    assert state["version"] == 2 and "networks" not in state


def test_to_plain_converts_numpy_and_refuses_other_objects():
    from torchrl_goexplore.learning.checkpoint import to_plain

    plain = to_plain({"a": np.float32(1.5), "b": np.arange(3), "c": (np.int64(2),)})
    assert type(plain["a"]) is float and type(plain["c"][0]) is int
    assert torch.equal(plain["b"], torch.arange(3))
    with pytest.raises(TypeError, match="set"):
        to_plain({"s": {1, 2}})


def _break_demos(case, folder):
    buffer = folder / "buffer"
    targets = {
        "report_missing": folder / "report.json",
        "report_empty": folder / "report.json",
        "report_truncated": folder / "report.json",
        "report_garbage": folder / "report.json",
        "demos_json_missing": buffer / "demos.json",
        "demos_json_empty": buffer / "demos.json",
        "demos_json_truncated": buffer / "demos.json",
        "demos_json_garbage": buffer / "demos.json",
        "demos_json_missing_keys": buffer / "demos.json",
        "storage_meta_truncated": buffer / "storage" / "meta.json",
        "memmap_missing": buffer / "storage" / "returns.memmap",
        "memmap_truncated": buffer / "storage" / "sim_chunk.memmap",
        "memmap_empty": buffer / "storage" / "action.memmap",
        "storage_pickle": buffer / "storage" / "other.pickle",
    }
    file = targets[case]
    if case.endswith("_missing"):
        file.unlink()
    elif case.endswith("_empty"):
        file.write_bytes(b"")
    elif case.endswith("_truncated"):
        data = file.read_bytes()
        file.write_bytes(data[: len(data) // 2])
    elif case.endswith("_garbage"):
        file.write_bytes(b"\x00\xff not json \x13")
    elif case == "demos_json_missing_keys":
        file.write_text(json.dumps({"sources": ["corridor"]}))
    elif case == "storage_pickle":
        file.write_bytes(pickle.dumps({"x": 1}))
    return file


DEMO_CASES = [
    "report_missing",
    "report_empty",
    "report_truncated",
    "report_garbage",
    "demos_json_missing",
    "demos_json_empty",
    "demos_json_truncated",
    "demos_json_garbage",
    "demos_json_missing_keys",
    "storage_meta_truncated",
    "memmap_missing",
    "memmap_truncated",
    "memmap_empty",
    "storage_pickle",
]


@pytest.mark.parametrize("case", DEMO_CASES)
def test_broken_demonstration_folders_are_refused_in_one_line(case, demos_dir, tmp_path):
    folder = tmp_path / "demos"
    shutil.copytree(demos_dir, folder)
    file = _break_demos(case, folder)
    with pytest.raises(SystemExit) as err:
        load_demos(folder)
    _one_line_naming(err, file)


def test_a_sampler_file_of_an_earlier_release_is_not_read(demos_dir, tmp_path):
    # the buffer samples with TorchRL's samplers, which keep no state on disk
    folder = tmp_path / "demos"
    shutil.copytree(demos_dir, folder)
    (folder / "buffer" / "sampler").mkdir(exist_ok=True)
    (folder / "buffer" / "sampler" / "sampler.json").write_bytes(b"\x00\xff not json \x13")
    demos, _ = load_demos(folder)
    assert len(demos) == 1


def test_demonstrations_without_the_entries_robustification_reads(tmp_path):
    folder = _demos_folder(tmp_path / "demos", _demo(drop=("returns",)))
    with pytest.raises(SystemExit) as err:
        load_demos(folder)
    assert "returns" in _one_line_naming(err, folder / "buffer")


def test_the_buffers_pickled_prefetch_queue_is_never_loaded(demos_dir, tmp_path):
    folder = tmp_path / "demos"
    shutil.copytree(demos_dir, folder)
    marker = tmp_path / "code-ran"
    (folder / "buffer" / "prefetch.pkl").write_bytes(pickle.dumps(_RunsCode(marker)))
    with pytest.raises(SystemExit) as err:  # a replaced file: its manifest entry differs
        load_demos(folder)
    _one_line_naming(err, folder / "buffer" / "prefetch.pkl")
    assert not marker.exists()


def test_env_workers_receive_only_the_demo_entries_they_read():
    from torchrl_goexplore.robustify import Robustifier, RobustifyConfig, RobustifyTask
    from torchrl_goexplore.robustify.envs import make_robustify_env
    from torchrl_goexplore.robustify.transforms import DEMO_KEYS

    task = RobustifyTask("corridor", "corridor", corridor={"length": 5})
    demo = _demo()
    demo["observation"] = torch.zeros(5, 4096)  # a large entry the workers never read
    config = RobustifyConfig(num_envs=2, num_sil_envs=1)
    trainer = Robustifier(task, [demo], config)
    assert all(set(d.keys()) == set(DEMO_KEYS) for d in trainer.env.base_env.demos)
    trainer.close()
    # the stack whose factories go to ParallelEnv workers
    env = make_robustify_env(
        task, [demo], torch.tensor([4]), torch.tensor([0.0]), config.resolved(task), stack="serial"
    )
    factories = env.base_env.create_env_fn
    for factory in factories:
        assert all(set(d.keys()) == set(DEMO_KEYS) for d in factory.demos)
    lean = len(pickle.dumps(factories[0]))
    full = len(pickle.dumps(type(factories[0])(**{**vars(factories[0]), "demos": [demo]})))
    assert full - lean >= 5 * 4096 * 4  # the observations stayed in the driver
    env.close(raise_if_closed=False)
