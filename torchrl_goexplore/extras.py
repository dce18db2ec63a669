"""Optional dependencies: which extra of the package brings which module.

The core install (torch, torchrl, tensordict, gymnasium) imports the package and runs
``goexplore --help``; the games, the robot, Minari, Ray and the run report are extras. A
command that reaches a module of a missing extra stops with one line naming the extra.
"""

from __future__ import annotations

import importlib.util
from typing import Any

__all__ = [
    "EXTRA_OF_MODULE",
    "MissingExtraError",
    "check_command",
    "extra_for_env",
    "missing_extra",
    "require",
    "run_command",
]

# top-level module -> the extra that installs it
EXTRA_OF_MODULE = {
    "ale_py": "atari",
    "mujoco": "robotics",
    "gymnasium_robotics": "robotics",
    "minari": "minari",
    "h5py": "minari",
    "ray": "ray",
    "matplotlib": "report",
    "imageio": "report",
    "imageio_ffmpeg": "report",
    "tensorboard": "dev",
    "wandb": "dev",
    "mlflow": "dev",
}

_ENV_MODULES = {"atari": ("ale_py",), "robotics": ("mujoco", "gymnasium_robotics")}


class MissingExtraError(ImportError):
    """A module of an optional extra is not installed; the message names the extra."""


def extra_for_env(env_id: str) -> str | None:
    """The extra an env id needs: ``"atari"`` for ``ALE/...``, ``"robotics"`` for Fetch.

    Examples:
        >>> extra_for_env("ALE/Pitfall-v5"), extra_for_env("FetchPickAndPlace-v4")
        ('atari', 'robotics')
    """
    if env_id.startswith("ALE/"):
        return "atari"
    if env_id.startswith("Fetch"):
        return "robotics"
    return None


def missing_extra(what: str, module: str) -> str:
    """The one-line message for a command that needs the extra of ``module``.

    Examples:
        >>> print(missing_extra("goexplore explore --env ALE/Pong-v5", "ale_py"))
        goexplore explore --env ALE/Pong-v5: needs the 'atari' extra: pip install torchrl-goexplore[atari]
    """  # noqa: E501
    extra = EXTRA_OF_MODULE.get(module.split(".")[0])
    if extra is None:
        return f"{what}: needs the Python module {module!r}: pip install {module}"
    if extra == "dev":
        package = {"mlflow": "mlflow-skinny"}.get(module, module)
        return f"{what}: needs {package}: pip install {package}"
    return f"{what}: needs the '{extra}' extra: pip install torchrl-goexplore[{extra}]"


def require(what: str, *modules: str) -> None:
    """Raises :class:`MissingExtraError` naming the extra of the first missing module.

    Examples:
        >>> require("goexplore plot", "json")
        >>> require("goexplore x", "surely_not_installed_module")
        Traceback (most recent call last):
        ...
        torchrl_goexplore.extras.MissingExtraError: goexplore x: needs the Python module 'surely_not_installed_module': pip install surely_not_installed_module
    """  # noqa: E501
    for module in modules:
        if importlib.util.find_spec(module) is None:
            raise MissingExtraError(missing_extra(what, module))


def require_env(what: str, env_id: str) -> None:
    """:func:`require` of the modules that ``env_id``'s extra brings."""
    extra = extra_for_env(env_id)
    if extra is not None:
        require(f"{what} --env {env_id}", *_ENV_MODULES[extra])


def check_command(args: Any) -> None:
    """Checks before a ``goexplore`` command runs that the extras it needs are installed.

    The env of ``explore`` comes from ``--env`` or the config of ``--resume``; ``--logger``
    needs its backend; ``demos --minari`` needs Minari; ``report`` and ``video`` need the
    report extra.
    """
    from pathlib import Path

    from torchrl_goexplore.runs import CheckpointError, read_json

    command = args.command
    what = f"goexplore {command}"
    env_id = getattr(args, "env", None)
    if command == "explore" and env_id is None and getattr(args, "resume", None):
        try:
            env_id = read_json(Path(args.resume) / "run.json").get("env")
        except CheckpointError:
            env_id = None  # the command refuses the run itself, naming the damaged file
        what = f"goexplore explore --resume {args.resume}"
    if env_id:
        require_env(what, env_id)
    logger = getattr(args, "logger", None) or "csv"
    if logger != "csv":
        require(f"goexplore {command} --logger {logger}", logger)
    if command == "demos" and getattr(args, "minari", None):
        require("goexplore demos --minari", "minari")
    if command in ("report", "video"):
        require(what, "matplotlib", "imageio", "imageio_ffmpeg")
    if command == "plot":
        require(what, "matplotlib")


def run_command(args: Any) -> Any:
    """Runs a parsed ``goexplore`` command; a missing extra ends it with its one-line message
    (checked first by :func:`check_command`, and for any import of an extra's module the
    command reaches later, such as the env of a demonstration folder)."""
    what = f"goexplore {args.command}"
    try:
        check_command(args)
        return args.func(args)
    except MissingExtraError as err:
        raise SystemExit(str(err)) from None
    except ModuleNotFoundError as err:
        if err.name and err.name.split(".")[0] in EXTRA_OF_MODULE:
            raise SystemExit(missing_extra(what, err.name)) from None
        raise
