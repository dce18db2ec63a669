"""The sdist and the wheel: ranges in the metadata, and an install beside an existing torch.

Slow (a fresh venv): ``pytest -m slow tests/test_packaging.py`` (``.ci/run`` runs it).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import tomllib

import torchrl_goexplore

ROOT = Path(__file__).resolve().parents[1]
RANGED = ("torch", "torchrl", "tensordict")


def _requirements(pyproject: dict) -> dict[str, str]:
    out = {}
    for spec in pyproject["project"]["dependencies"]:
        name = re.match(r"[A-Za-z0-9_.-]+", spec).group(0).lower()
        out[name] = spec[len(name) :]
    return out


def test_core_dependencies_are_ranges():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    deps = _requirements(pyproject)
    expected = {"torch", "torchrl", "tensordict", "gymnasium", "numpy", "cloudpickle", "tqdm"}
    assert set(deps) == expected
    for name in RANGED:
        assert ">=" in deps[name] and "<" in deps[name] and "==" not in deps[name], deps[name]
    extras = pyproject["project"]["optional-dependencies"]
    assert {"atari", "robotics", "minari", "ray", "report", "dev", "all"} <= set(extras)
    assert any(s.startswith("mujoco>=3.3,<3.4") for s in extras["robotics"])
    assert pyproject["project"]["dynamic"] == ["version"]


def _env() -> dict[str, str]:
    # without PYTHONPATH: a checkout on it (and its egg-info) would stand in for the install
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def _run(*cmd, **kw):
    return subprocess.run(cmd, check=True, capture_output=True, text=True, env=_env(), **kw)


@pytest.mark.slow
def test_build_and_install_beside_torch(tmp_path):
    dist = tmp_path / "dist"
    _run(sys.executable, "-m", "build", "--outdir", str(dist), str(ROOT))
    (wheel,) = dist.glob("*.whl")
    (sdist,) = dist.glob("*.tar.gz")
    version = torchrl_goexplore.__version__
    assert wheel.name.startswith(f"torchrl_goexplore-{version}-") and version in sdist.name
    with zipfile.ZipFile(wheel) as z:
        meta = z.read(f"torchrl_goexplore-{version}.dist-info/METADATA").decode()
    requires = [
        line.split(": ", 1)[1] for line in meta.splitlines() if line.startswith("Requires-Dist")
    ]
    for name in RANGED:
        (spec,) = [r for r in requires if re.match(rf"{name}\b(?![-_])", r)]
        assert "==" not in spec and ">=" in spec and "<" in spec, spec
    # a clean venv that already holds a torch in range: installing must leave it alone
    venv = tmp_path / "venv"
    _run(sys.executable, "-m", "venv", str(venv))
    pip = [str(venv / "bin" / "python"), "-m", "pip", "--quiet"]
    _run(*pip, "install", "torch==2.13.0")
    torch_before = _run(*pip, "show", "torch").stdout
    out = _run(*pip[:-1], "install", str(wheel)).stdout
    assert "Requirement already satisfied: torch<2.14,>=2.13" in out, out
    installed = out.split("Successfully installed")[1]
    assert " torchrl-goexplore-" in installed and not re.search(r"(?<![\w-])torch-\d", installed)
    assert _run(*pip, "show", "torch").stdout == torch_before
    # every module but the pictures' imports with the core only (the extras' imports are lazy)
    code = (
        "import importlib, pkgutil, torchrl_goexplore as t\n"
        "names = [m.name for m in pkgutil.walk_packages(t.__path__, 'torchrl_goexplore.')]\n"
        "for name in names:\n"
        "    if name != 'torchrl_goexplore.plot':\n"
        "        importlib.import_module(name)\n"
        "print(len(names))"
    )
    assert int(_run(str(venv / "bin" / "python"), "-c", code).stdout.split()[-1]) > 30
    goexplore = str(venv / "bin" / "goexplore")
    assert "explore" in _run(goexplore, "--help").stdout
    missing = subprocess.run(
        [
            goexplore,
            "explore",
            "--env",
            "ALE/Pong-v5",
            "--cells",
            "downscaled",
            "--frames",
            "10",
            "--out",
            str(tmp_path / "run"),
        ],
        capture_output=True,
        text=True,
        env=_env(),
    )
    assert missing.returncode != 0
    assert missing.stderr.strip().splitlines()[-1] == (
        "goexplore explore --env ALE/Pong-v5: needs the 'atari' extra: "
        "pip install torchrl-goexplore[atari]"
    )
    # the sdist builds and installs too
    _run(*pip, "install", "--force-reinstall", "--no-deps", str(sdist))
    assert (
        _run(
            str(venv / "bin" / "python"),
            "-c",
            "import torchrl_goexplore as t; print(t.__version__)",
        ).stdout.strip()
        == version
    )
