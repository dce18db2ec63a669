"""The demonstrations folder that ``goexplore robustify`` reads (``goexplore demos``' output).

:func:`load_demos` checks every file it reads and names the one that is missing or damaged.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from torchrl_goexplore.runs import CheckpointError, read_json


def read_run_json(file: Path, what: str, required: tuple[str, ...] = ()) -> dict[str, Any]:
    """A JSON object from ``file``; ``SystemExit`` with one line naming it otherwise."""
    try:
        return read_json(file, required)
    except CheckpointError as err:
        raise SystemExit(f"{what} {err}") from None


def load_demos(folder: str | Path) -> tuple[list[Any], dict[str, Any]]:
    """The demonstrations of a ``goexplore demos`` folder and its report (with the
    exploration config of the runs they come from under ``"exploration"``).

    Raises:
        SystemExit: a missing, empty, truncated or corrupt file, or missing entries
            (one line naming the file; remake the folder with ``goexplore demos``).
    """
    from torchrl_goexplore.data import DemoBuffer
    from torchrl_goexplore.data.buffer import DemoBufferError
    from torchrl_goexplore.robustify.transforms import DEMO_KEYS

    folder = Path(folder)
    remake = "make the folder again with `goexplore demos`"
    if folder.is_file():
        raise SystemExit(f"--demos {folder} is a file, not a `goexplore demos` folder")
    if not (folder / "buffer").exists():
        raise SystemExit(f"--demos {folder}: no buffer/ ({remake})")
    report = read_run_json(folder / "report.json", "--demos")
    try:
        buffer = DemoBuffer.load(folder / "buffer")
    except DemoBufferError as err:
        raise SystemExit(f"--demos {err} ({remake})") from None
    if buffer.num_demos == 0:
        raise SystemExit(f"--demos {folder / 'buffer'}: no demonstrations ({remake})")
    if "exploration" not in report:
        source = Path(buffer.sources[0]) if buffer.sources else None
        if source is None or not (source / "collector.json").exists():
            raise SystemExit(
                f"--demos {folder / 'report.json'}: the report names no env and the source "
                f"run {source} is gone; give --env"
            )
        collector = read_run_json(source / "collector.json", "--demos", ("config",))
        report["exploration"] = collector["config"]
    demos = [buffer.demo(i).clone() for i in range(buffer.num_demos)]
    missing = [key for key in DEMO_KEYS if key not in demos[0].keys()]
    if missing:
        raise SystemExit(
            f"--demos {folder / 'buffer'}: the demonstrations have no {', '.join(missing)} "
            f"entries ({remake})"
        )
    return demos, report
