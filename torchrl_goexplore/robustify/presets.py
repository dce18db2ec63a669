"""Settings presets of ``goexplore robustify``: what met the targets, or the paper's.

A preset fills every setting the command line leaves out; a flag given on the command line
wins. ``"measured"`` holds, for each task, the settings of the runs that met the documented
targets (the robustification results page); ``"paper"`` holds the hyperparameters of SI 13-15
and the published runs (``../shared/DESIGN.md``). Settings no preset names keep the
command's own defaults (:data:`BASE`).

Examples:
    >>> settings = resolve_settings({"lr": 3e-4}, "measured", "fetch", {"demos": []})
    >>> settings["lr"], settings["num_envs"], settings["obs_norm"]
    (0.0003, 16, True)
    >>> resolve_settings({}, "paper", "atari", {"demos": []})["hidden"]
    800
"""

from __future__ import annotations

import math
from typing import Any

from torchrl_goexplore.modules.policies import fast_bfloat16

__all__ = ["BASE", "PRESETS", "preset_settings", "resolve_settings"]

PRESETS = ("measured", "paper")

BASE: dict[str, Any] = {
    "num_envs": 8,
    "sil_envs": 1,
    "rollout_len": 128,
    "epochs": 4,
    "minibatches": 1,
    "lr": 1e-4,
    "entropy": 1e-5,
    "threshold": 0.1,
    "hidden": None,
    "widths": "64,128,128",
    "grey": False,
    "conv_dtype": "float32",
    "obs_norm": False,
    "init_scale": 1.0,
    "bootstrap_truncated": False,
    "eval_every": None,
    "eval_episodes": 10,
    "eval_max_steps": None,
    "eval_stop_score": None,
}
"""The command's defaults: what a setting is when neither the command line nor the preset
gives it."""

_MEASURED: dict[str, dict[str, Any]] = {
    # FetchPickAndPlace, ten demonstrations of exploration seed 0, 1M steps: 0.88, 0.98 and
    # 0.86 success from the true start over 100 episodes (seeds 0, 1, 2; sampled actions);
    # without the last two entries seeds 0 and 2 had 0.01 and 0.38
    "fetch": {
        "num_envs": 16,
        "sil_envs": 2,
        "minibatches": 4,
        "epochs": 4,
        "lr": 5e-4,
        "obs_norm": True,
        "bootstrap_truncated": True,
        "init_scale": 0.3,
        "eval_every": 100_000,
        "eval_episodes": 20,
    },
    # Montezuma's Revenge, the first key: 70 of 100 episodes from the true start in an hour
    "atari": {
        "hidden": 256,
        "widths": "32,64,64",
        "grey": True,
        "conv_dtype": "bfloat16",
        "lr": 2.5e-4,
        "threshold": 0.2,
        "eval_every": 100_000,
        "eval_episodes": 10,
    },
    # the corridor of the CI check
    "corridor": {},
}

_PAPER: dict[str, dict[str, Any]] = {
    kind: {
        "num_envs": 32,
        "sil_envs": 2,  # 2 SIL actors per 32 envs
        "rollout_len": 128,
        "epochs": 4,
        "minibatches": 1,
        "lr": 1e-4,
        "entropy": 1e-5,
        "threshold": 0.1,
        **extra,
    }
    for kind, extra in (
        ("atari", {"hidden": 800, "widths": "64,128,128", "grey": False}),
        ("fetch", {}),
        ("corridor", {}),
    )
}


def preset_settings(
    preset: str, kind: str, report: dict[str, Any], device: str = "cpu"
) -> dict[str, Any]:
    """The settings ``preset`` gives for a task ``kind`` and its demonstrations' report.

    Atari's measured evaluation stops an episode at the demonstrations' best score and
    after twice the longest demonstration (rounded up to 100 steps), as the first-key run
    did (score 100, 400 steps for a 195-step demonstration). Its bfloat16 convolutions
    become float32 where the learner's ``device`` would only emulate bfloat16
    (:func:`~torchrl_goexplore.modules.policies.fast_bfloat16`).

    Raises:
        ValueError: an unknown preset or task kind.
    """
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {PRESETS}, got {preset!r}")
    table = _MEASURED if preset == "measured" else _PAPER
    if kind not in table:
        raise ValueError(f"task kind must be one of {tuple(table)}, got {kind!r}")
    settings = dict(table[kind])
    demos = report.get("demos") or []
    if preset == "measured" and kind == "atari" and demos:
        longest = max(int(d["length"]) for d in demos)
        settings["eval_max_steps"] = 100 * math.ceil(2 * longest / 100)
        settings["eval_stop_score"] = max(float(d["score"]) for d in demos)
    if settings.get("conv_dtype") == "bfloat16" and not fast_bfloat16(device):
        settings["conv_dtype"] = "float32"
    return settings


def resolve_settings(
    given: dict[str, Any], preset: str, kind: str, report: dict[str, Any]
) -> dict[str, Any]:
    """Every setting of :data:`BASE`: from ``given`` (the command line; ``None`` means not
    given), else the preset, else :data:`BASE`. A preset's minibatch count is capped at
    the number of training envs when fewer are given (minibatches split the envs).
    ``given["device"]`` (default ``"cpu"``) is the learner's device, which decides the
    preset's convolution precision."""
    from_preset = preset_settings(preset, kind, report, given.get("device") or "cpu")
    settings = {}
    for key, default in BASE.items():
        value = given.get(key)
        settings[key] = value if value is not None else from_preset.get(key, default)
    if given.get("minibatches") is None and settings["minibatches"] > settings["num_envs"]:
        # a preset's minibatches split its own env count; fewer envs given, fewer splits
        settings["minibatches"] = settings["num_envs"]
    return settings
