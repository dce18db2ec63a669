"""Experiment loggers of the ``goexplore`` commands, built with TorchRL's ``get_logger``.

``--logger csv`` (the default) writes ``<log_dir>/<exp_name>/scalars/*.csv``;
``tensorboard`` writes event files under ``<log_dir>/<exp_name>``; ``wandb`` writes a run
under ``<log_dir>/wandb`` (offline, no network, unless ``WANDB_MODE`` says otherwise);
``mlflow`` writes a file store under ``<log_dir>/mlruns``.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from torchrl_goexplore.extras import MissingExtraError

__all__ = ["LOGGERS", "log_demos_report", "log_evaluation", "log_scalars", "make_logger"]

LOGGERS = ("csv", "tensorboard", "wandb", "mlflow")

# the module each backend imports, and the package that brings it
_BACKEND_PACKAGES = {
    "tensorboard": ("tensorboard", "tensorboard"),
    "wandb": ("wandb", "wandb"),
    "mlflow": ("mlflow", "mlflow-skinny"),
}


def make_logger(kind: str, log_dir: str | Path, exp_name: str) -> Any:
    """A TorchRL logger of ``kind`` writing under ``log_dir``.

    Args:
        kind: one of ``"csv"``, ``"tensorboard"``, ``"wandb"``, ``"mlflow"``.
        log_dir: the run folder.
        exp_name: the experiment name (the sub-folder of CSV and TensorBoard logs).

    Raises:
        ValueError: an unknown ``kind``.
        MissingExtraError: the backend's package is not installed.

    Examples:
        >>> import tempfile
        >>> folder = tempfile.mkdtemp()
        >>> logger = make_logger("csv", folder, "logs")
        >>> logger.log_scalar("cells", 3.0, step=100)
        >>> sorted(p.name for p in (Path(folder) / "logs" / "scalars").iterdir())
        ['cells.csv']
    """
    from torchrl.record.loggers import get_logger

    if kind not in LOGGERS:
        raise ValueError(f"--logger must be one of {LOGGERS}, got {kind!r}")
    log_dir = Path(log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    kwargs: dict[str, Any] = {}
    if kind in _BACKEND_PACKAGES:
        import importlib.util

        module, package = _BACKEND_PACKAGES[kind]
        if importlib.util.find_spec(module) is None:
            raise MissingExtraError(f"--logger {kind}: needs {package}: pip install {package}")
    if kind == "wandb":
        # offline unless the user chose a mode: a run must not need an account or a network
        mode = os.environ.get("WANDB_MODE", "offline")
        kwargs["wandb_kwargs"] = {"project": "torchrl-goexplore", "mode": mode}
        return get_logger("wandb", str(log_dir), exp_name, **kwargs)
    if kind == "mlflow":
        # a file store in the run folder, as TorchRL's get_logger makes it; MLflow 3 asks
        # for an explicit opt-in to file stores, given here for this store only
        with _environ(MLFLOW_ALLOW_FILE_STORE="true"):
            return get_logger("mlflow", str(log_dir / "mlruns"), exp_name)
    return get_logger(kind, str(log_dir), exp_name)


@contextlib.contextmanager
def _environ(**values: str) -> Iterator[None]:
    """Sets environment variables the user has not set, for the ``with`` block only."""
    added = {k: v for k, v in values.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for key in added:
            os.environ.pop(key, None)


def log_scalars(logger: Any, values: dict[str, Any], step: int) -> None:
    """Logs every number of ``values`` (``None`` and non-numbers are skipped) at ``step``.

    Examples:
        >>> import tempfile
        >>> logger = make_logger("csv", tempfile.mkdtemp(), "logs")
        >>> log_scalars(logger, {"mean_score": 2.5, "note": "x", "ci": None}, step=0)
    """
    for key, value in values.items():
        if isinstance(value, int | float) and not isinstance(value, bool):
            logger.log_scalar(key, float(value), step=step)


def log_demos_report(logger: Any, report: dict[str, Any]) -> None:
    """Logs a ``goexplore demos`` report: totals at step 0, then each demonstration's length
    and score at its index.

    Examples:
        >>> import tempfile
        >>> logger = make_logger("csv", tempfile.mkdtemp(), "logs")
        >>> log_demos_report(logger, {"steps": 12, "demos": [{"length": 12, "score": 1.0}]})
    """
    totals = {k: report.get(k) for k in ("steps", "reward_multiplier", "disk_bytes_per_1000_steps")}
    log_scalars(logger, {"demos": len(report["demos"]), **totals}, step=0)
    for i, demo in enumerate(report["demos"]):
        log_scalars(logger, {"demo_length": demo["length"], "demo_score": demo["score"]}, step=i)


def log_evaluation(logger: Any, summary: dict[str, Any]) -> None:
    """Logs the figures of a ``goexplore evaluate`` summary at the frames trained.

    Examples:
        >>> import tempfile
        >>> logger = make_logger("csv", tempfile.mkdtemp(), "logs")
        >>> log_evaluation(logger, {"mean_score": 1.0, "ci95": [0.5, 1.5], "frames_trained": 9})
    """
    keys = ("mean_score", "mean_length", "success_rate", "episodes")
    values = {k: summary[k] for k in keys if k in summary}
    if summary.get("ci95"):
        values["ci95_low"], values["ci95_high"] = summary["ci95"]
    log_scalars(logger, values, step=summary.get("frames_trained", 0))
