"""``--logger``: every backend writes its files under the run folder, offline."""

from __future__ import annotations

import importlib.util
import json

import pytest

from torchrl_goexplore.cli import main
from torchrl_goexplore.extras import MissingExtraError
from torchrl_goexplore.loggers import LOGGERS, make_logger

# what each backend leaves under the run folder
_FILES = {
    "csv": "logs/scalars/cells.csv",
    "tensorboard": "logs/events.out.tfevents.*",
    "wandb": "wandb/offline-run-*/run-*.wandb",
    "mlflow": "mlruns/*/*/metrics/cells",
}
_MODULE = {"tensorboard": "tensorboard", "wandb": "wandb", "mlflow": "mlflow"}


def _installed(kind: str) -> bool:
    return kind not in _MODULE or importlib.util.find_spec(_MODULE[kind]) is not None


@pytest.mark.parametrize("kind", LOGGERS)
def test_backend_writes_its_files(kind, tmp_path, monkeypatch):
    if not _installed(kind):
        pytest.skip(f"{_MODULE[kind]} is not installed (it comes with the dev extra)")
    monkeypatch.delenv("WANDB_MODE", raising=False)
    monkeypatch.setenv("WANDB_SILENT", "true")
    logger = make_logger(kind, tmp_path, "logs")
    for step in range(3):
        logger.log_scalar("cells", float(10 * step), step=step)
    if kind == "wandb":
        logger.experiment.finish()
    files = list(tmp_path.glob(_FILES[kind]))
    assert files and all(f.stat().st_size > 0 for f in files), sorted(tmp_path.rglob("*"))
    if kind == "csv":
        assert files[0].read_text().splitlines() == ["0,0.0", "1,10.0", "2,20.0"]
    if kind == "mlflow":
        values = [line.split()[1] for line in files[0].read_text().splitlines()]
        assert values == ["0.0", "10.0", "20.0"]


def test_explore_with_tensorboard(tmp_path):
    if not _installed("tensorboard"):
        pytest.skip("tensorboard is not installed (it comes with the dev extra)")
    out = tmp_path / "mr"
    argv = ["explore", "--env", "ALE/MontezumaRevenge-v5", "--cells", "montezuma"]
    argv += ["--frames", "4000", "--out", str(out), "--cells-per-iteration", "10"]
    assert main(argv + ["--steps", "20", "--logger", "tensorboard", "--log-every", "1"]) == 0
    assert list((out / "logs").glob("events.out.tfevents.*"))
    assert not (out / "logs" / "scalars").exists()
    assert json.loads((out / "summary.json").read_text())["cells"] > 0


def test_unknown_logger_and_missing_backend(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="--logger must be one of"):
        make_logger("neptune", tmp_path, "logs")
    with pytest.raises(SystemExit):
        main(["explore", "--logger", "neptune"])
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "wandb" else real(name, *a)
    )
    with pytest.raises(MissingExtraError, match="pip install wandb"):
        make_logger("wandb", tmp_path, "logs")
