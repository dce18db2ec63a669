"""Pages and videos of run folders: ``goexplore report`` and ``goexplore video``.

The top layer with the command line: it reads the folders every system writes, and no
other module imports it.
"""

from torchrl_goexplore.reporting.frames import write_video
from torchrl_goexplore.reporting.report import build_report, report_kind, write_report
from torchrl_goexplore.reporting.video import (
    run_kind,
    video_of_archive,
    video_of_checkpoint,
    video_of_demo,
)

__all__ = [
    "build_report",
    "report_kind",
    "run_kind",
    "video_of_archive",
    "video_of_checkpoint",
    "video_of_demo",
    "write_report",
    "write_video",
]
