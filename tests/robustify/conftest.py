"""Fixtures shared by the robustification tests."""

import json

import numpy as np
import pytest

from torchrl_goexplore.data import ArchiveTrajectory, DemoBuffer, replay_demonstration
from torchrl_goexplore.envs.toy import CodeCorridorEnv


@pytest.fixture(scope="module")
def demos_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demos")
    env_fn = lambda: CodeCorridorEnv(length=5)  # noqa: E731
    code = env_fn().code.copy()
    demo = replay_demonstration(
        env_fn, ArchiveTrajectory(code, np.array([0, 0, 0, 0, 1.0]), 1.0), snapshot_every=1
    )
    buffer = DemoBuffer(len(demo), scratch_dir=folder / "scratch")
    buffer.add_demo(demo, "corridor")
    buffer.save(folder / "buffer")
    report = {"exploration": {"env": "corridor", "cells": "corridor", "corridor": {"length": 5}}}
    (folder / "report.json").write_text(json.dumps(report))
    return folder
