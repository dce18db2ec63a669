"""Settings presets of ``goexplore robustify``: what met the targets, or the paper's.

A preset fills every setting the command line leaves out; a flag given on the command line
wins. ``"measured"`` holds, for each task, the settings of the runs that met the documented
targets (the robustification results page); ``"paper"`` holds the hyperparameters of SI 13-15
and the published runs (``../shared/DESIGN.md``). Each task declares its own
(:meth:`~torchrl_goexplore.tasks.Task.robustify_preset`). Settings no preset names keep the
command's own defaults (:data:`BASE`).

Examples:
    >>> settings = resolve_settings({"lr": 3e-4}, "measured", "fetch", {"demos": []})
    >>> settings["lr"], settings["num_envs"], settings["obs_norm"]
    (0.0003, 16, True)
    >>> resolve_settings({}, "paper", "montezuma", {"demos": []})["hidden"]
    800
"""

from __future__ import annotations

from typing import Any

from torchrl_goexplore.modules.policies import fast_bfloat16
from torchrl_goexplore.tasks import get_task

__all__ = ["BASE", "PRESETS", "preset_settings", "resolve_settings"]

PRESETS = ("measured", "paper")

BASE: dict[str, Any] = {
    "num_envs": 8,
    "sil_envs": 1,
    "rollout_len": 128,
    "epochs": 4,
    "minibatches": 1,
    "lr": 1e-4,
    "entropy_coeff": 1e-5,
    "threshold": 0.1,
    "hidden": None,
    "widths": "64,128,128",
    "grey": False,
    "conv_dtype": "float32",
    "obs_norm": False,
    "init_scale": 1.0,
    "network": "paper",
    "bootstrap_truncated": False,
    "eval_every": None,
    "eval_episodes": 10,
    "eval_max_steps": None,
    "eval_stop_score": None,
}
"""The command's defaults: what a setting is when neither the command line nor the preset
gives it."""

# The published runs' settings every task shares; a task adds its own (its network).
_PAPER: dict[str, Any] = {
    "num_envs": 32,
    "sil_envs": 2,  # 2 SIL actors per 32 envs
    "rollout_len": 128,
    "epochs": 4,
    "minibatches": 1,
    "lr": 1e-4,
    "entropy_coeff": 1e-5,
    "threshold": 0.1,
}


def preset_settings(
    preset: str, task: str, report: dict[str, Any], device: str = "cpu"
) -> dict[str, Any]:
    """The settings ``preset`` gives for a task and its demonstrations' report: the task's
    own (:meth:`~torchrl_goexplore.tasks.Task.robustify_preset`), on the paper's shared
    ones for ``"paper"``. bfloat16 convolutions become float32 where the learner's
    ``device`` would only emulate bfloat16
    (:func:`~torchrl_goexplore.modules.policies.fast_bfloat16`).

    Raises:
        ValueError: an unknown preset or task.
    """
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {PRESETS}, got {preset!r}")
    own = get_task(task).robustify_preset(preset, report)
    settings = {**_PAPER, **own} if preset == "paper" else dict(own)
    if settings.get("conv_dtype") == "bfloat16" and not fast_bfloat16(device):
        settings["conv_dtype"] = "float32"
    return settings


def resolve_settings(
    given: dict[str, Any], preset: str, task: str, report: dict[str, Any]
) -> dict[str, Any]:
    """Every setting of :data:`BASE`: from ``given`` (the command line; ``None`` means not
    given), else the preset, else :data:`BASE`. A preset's minibatch count is capped at
    the number of training envs when fewer are given (minibatches split the envs).
    ``given["device"]`` (default ``"cpu"``) is the learner's device, which decides the
    preset's convolution precision."""
    from_preset = preset_settings(preset, task, report, given.get("device") or "cpu")
    settings = {}
    for key, default in BASE.items():
        value = given.get(key)
        settings[key] = value if value is not None else from_preset.get(key, default)
    if given.get("minibatches") is None and settings["minibatches"] > settings["num_envs"]:
        # a preset's minibatches split its own env count; fewer envs given, fewer splits
        settings["minibatches"] = settings["num_envs"]
    return settings
