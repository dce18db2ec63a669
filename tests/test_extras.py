"""Core-only installs: the messages that name a missing extra."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import pytest

from torchrl_goexplore.cli import main
from torchrl_goexplore.extras import missing_extra


def _hide(monkeypatch, *modules):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name in modules else real(name, *a)
    )


def test_explore_names_the_atari_extra(monkeypatch, tmp_path, capsys):
    _hide(monkeypatch, "ale_py")
    argv = ["explore", "--env", "ALE/Pong-v5", "--cells", "downscaled", "--frames", "10"]
    with pytest.raises(SystemExit) as err:
        main(argv + ["--out", str(tmp_path)])
    assert str(err.value) == (
        "goexplore explore --env ALE/Pong-v5: needs the 'atari' extra: "
        "pip install torchrl-goexplore[atari]"
    )


def test_fetch_and_report_name_their_extras(monkeypatch, tmp_path):
    _hide(monkeypatch, "mujoco", "imageio")
    argv = ["explore", "--env", "FetchPickAndPlace-v4", "--cells", "fetch", "--frames", "10"]
    with pytest.raises(SystemExit, match=r"needs the 'robotics' extra: .*\[robotics\]$"):
        main(argv + ["--out", str(tmp_path)])
    with pytest.raises(SystemExit, match=r"goexplore report: needs the 'report' extra"):
        main(["report", str(tmp_path)])


def test_an_import_reached_later_names_its_extra():
    assert missing_extra("goexplore demos", "minari.data_collector").endswith(
        "pip install torchrl-goexplore[minari]"
    )


def test_help_imports_no_extra():
    # torchrl.envs itself imports mujoco when it is installed: count only what we add
    code = (
        "import sys, torchrl.envs, torchrl.record.loggers\n"
        "before = set(sys.modules)\n"
        "import torchrl_goexplore.cli as c\n"
        "try:\n    c.main(['--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('ale_py', 'mujoco', 'gymnasium_robotics', 'minari',"
        " 'matplotlib', 'imageio', 'wandb', 'mlflow', 'tensorboard')"
        " if m in sys.modules and m not in before))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_logger_backend_is_checked_before_the_run(monkeypatch, tmp_path):
    _hide(monkeypatch, "mlflow")
    argv = ["explore", "--env", "ALE/Pong-v5", "--cells", "downscaled", "--frames", "10"]
    with pytest.raises(SystemExit) as err:
        main(argv + ["--out", str(tmp_path / "run"), "--logger", "mlflow"])
    assert str(err.value) == (
        "goexplore explore --logger mlflow: needs mlflow-skinny: pip install mlflow-skinny"
    )
    assert not (tmp_path / "run").exists()
