"""``goexplore report RUN_DIR``: one self-contained HTML page about a run folder.

The page needs no server and no network: pictures are inline PNGs (base64) and the video of
the best trajectory is a WebM (VP9) ``data:`` URI, or ``--video-file`` writes it next to the
page. It works for every folder the commands leave behind:

* exploration (``goexplore explore``): the summary, the curves of cells, rooms, best score
  and frames/s against frames, the rooms found (Montezuma's Revenge, Pitfall) or the archive
  map (Fetch: cells at the object's position coloured by score), the best trajectory;
* demonstrations (``goexplore demos``): the list of demonstrations, the first one's video;
* robustification (``goexplore robustify``): the summary, the backward curriculum and the
  evaluation curves, an episode of the policy;
* evaluation (``goexplore evaluate``): the summary and the scores.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import re
import tempfile
from pathlib import Path
from typing import Any

from torchrl_goexplore.runs import read_json

__all__ = ["build_report", "report_kind", "summary_rows", "write_report"]

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; padding: 0 1.5em;
       max-width: 1100px; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
td, th { border: 1px solid #ddd; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #f4f4f4; } img { max-width: 100%; } video { max-width: 100%; }
.note { color: #666; font-size: 0.9em; }
"""


def report_kind(folder: str | Path) -> str:
    """``"exploration"``, ``"demos"``, ``"robustify"`` or ``"evaluation"``.

    Raises:
        ValueError: the folder is none of them.
    """
    folder = Path(folder)
    summary = folder / "summary.json"
    if summary.exists() and "checkpoint" in read_json(summary):
        return "evaluation"
    from torchrl_goexplore.reporting.video import run_kind

    return run_kind(folder)


def _title_kind(folder: Path, kind: str) -> str:
    """The kind a page's title names: the command that wrote the folder, where it says."""
    from torchrl_goexplore.runs.folder import read_owner

    owner = read_owner(folder)
    return "policy-explore" if owner and owner["command"] == "policy-explore" else kind


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:,.4g}" if abs(value) < 1e6 else f"{value:,.0f}"
    if isinstance(value, int) and not isinstance(value, bool):
        return f"{value:,}"
    return str(value)


def summary_rows(summary: dict[str, Any], skip: tuple[str, ...] = ()) -> list[tuple[str, str]]:
    """The ``(name, value)`` rows of a summary table: numbers, strings and short lists;
    nested dicts are flattened with dots, long lists are counted.

    Examples:
        >>> summary_rows({"frames": 300000, "task": {"kind": "atari"}, "scores": list(range(50))})
        [('frames', '300,000'), ('task.kind', 'atari'), ('scores', '50 values')]
    """
    rows = []
    for key, value in summary.items():
        if key in skip:
            continue
        if isinstance(value, dict):
            rows += summary_rows({f"{key}.{k}": v for k, v in value.items()})
        elif isinstance(value, list) and (
            len(value) > 8 or any(isinstance(v, list | dict) for v in value)
        ):
            rows.append((key, f"{len(value)} values"))
        elif isinstance(value, list):
            rows.append((key, ", ".join(_fmt(v) for v in value)))
        else:
            rows.append((key, _fmt(value)))
    return rows


def _table(rows: list[tuple[str, str]]) -> str:
    body = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


def _png(fig: Any) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return _img(buf.getvalue(), "")


def _img(data: bytes, alt: str) -> str:
    encoded = base64.b64encode(data).decode()
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{encoded}">'


def _curves(points: dict[str, tuple[list[float], list[float]]], title: str) -> str:
    """One panel per named ``(frames, values)`` series."""
    from torchrl_goexplore.plot import plt

    if not points:
        return ""
    fig, axes = plt.subplots(1, len(points), figsize=(3.6 * len(points), 3.0), squeeze=False)
    for ax, (name, (x, y)) in zip(axes[0], points.items()):
        ax.plot(x, y, marker="." if len(x) < 30 else None)
        ax.set_title(name)
        ax.set_xlabel("frames")
        ax.grid(alpha=0.3)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 3))
    fig.suptitle(title)
    fig.tight_layout()
    return _png(fig)


def _series(history: list[dict[str, Any]], key: str) -> tuple[list[float], list[float]]:
    rows = [(h["frames"], h[key]) for h in history if h.get(key) is not None]
    return [r[0] for r in rows], [r[1] for r in rows]


def _exploration_curves(history: list[dict[str, Any]]) -> str:
    best = [
        {
            "frames": h["frames"],
            "best": max(
                v for v in (h.get("max_score"), h.get("max_cell_score"), 0.0) if v is not None
            ),
        }
        for h in history
    ]
    points = {"cells": _series(history, "cells")}
    if any(h.get("rooms") is not None for h in history):
        points["rooms"] = _series(history, "rooms")
    points["best score"] = _series(best, "best")
    points["frames/s"] = _series(history, "frames_per_second")
    return _curves(points, "exploration")


def _archive_map(run: Path, config: dict[str, Any]) -> str:
    """The task's picture of the archive (rooms found, an archive map) under its heading,
    or nothing."""
    from torchrl_goexplore.archive import Archive
    from torchrl_goexplore.explore.run import run_task

    task = run_task(config)
    archive = Archive.load(run / "archive.npz", fields_fn=task.explore_cells(config).decode)
    buf = io.BytesIO()
    if not task.draw_archive(archive, config, buf):
        return ""
    return f"<h2>{html.escape(task.archive_title)}</h2>" + _img(buf.getvalue(), "")


def _video_html(make: Any, out: Path, video_file: bool) -> tuple[str, dict[str, Any] | None]:
    """Writes a WebM with ``make(path)`` and returns its ``<video>`` element."""
    with tempfile.TemporaryDirectory() as tmp:
        path = out.with_suffix(".webm") if video_file else Path(tmp) / "best.webm"
        try:
            result = make(path)
        except ValueError as err:
            return f'<p class="note">no video: {html.escape(str(err))}</p>', None
        src = (
            path.name
            if video_file
            else ("data:video/webm;base64," + base64.b64encode(path.read_bytes()).decode())
        )
    element = (
        f'<video id="best-video" controls autoplay muted loop playsinline src="{src}"></video>'
    )
    facts = {k: v for k, v in result.items() if k != "out"}
    return element + _table(summary_rows(facts)), result


def _exploration(run: Path, out: Path, video: bool, video_file: bool) -> list[str]:
    from torchrl_goexplore.reporting.video import video_of_archive

    summary = read_json(run / "summary.json")
    config = read_json(run / "collector.json", required=("config",))["config"]
    parts = ["<h2>Summary</h2>", _table(summary_rows(summary))]
    if video:
        element, _ = _video_html(lambda p: video_of_archive(run, p), out, video_file)
        parts += ["<h2>Best trajectory</h2>", element]
    history_file = run / "history.json"
    if history_file.exists():
        parts += ["<h2>Curves</h2>", _exploration_curves(read_json(history_file, expect=list))]
    if summary.get("score_milestones"):
        rows = [(_fmt(s), _fmt(f)) for f, s in summary["score_milestones"]]
        parts += ["<h2>Score milestones</h2>", _table([("score", "first reached at frame")] + rows)]
    parts.append(_archive_map(run, config))
    return parts


def _demos(run: Path, out: Path, video: bool, video_file: bool) -> list[str]:
    from torchrl_goexplore.reporting.video import video_of_demo

    report = read_json(run / "report.json")
    rows = [("demo", "length", "score", "source")] + [
        (str(i), _fmt(d["length"]), _fmt(d["score"]), d.get("source", ""))
        for i, d in enumerate(report["demos"])
    ]
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows
    )
    parts = ["<h2>Summary</h2>", _table(summary_rows(report, skip=("demos", "exploration")))]
    parts += ["<h2>Demonstrations</h2>", f"<table>{body}</table>"]
    if "exploration" in report:
        parts += ["<h2>Exploration config</h2>", _table(summary_rows(report["exploration"]))]
    if video:
        element, _ = _video_html(lambda p: video_of_demo(run, p, 0), out, video_file)
        parts += ["<h2>Demonstration 0</h2>", element]
    return parts


def _read_scalars(folder: Path) -> dict[str, tuple[list[float], list[float]]]:
    out = {}
    for file in sorted(folder.glob("*.csv")):
        with file.open() as f:
            rows = [(float(a), float(b)) for a, b in csv.reader(f)]
        out[file.stem] = ([r[0] for r in rows], [r[1] for r in rows])
    return out


def _robustify(run: Path, out: Path, video: bool, video_file: bool) -> list[str]:
    from torchrl_goexplore.plot import plt
    from torchrl_goexplore.reporting.video import video_of_checkpoint

    summary = read_json(run / "summary.json")
    parts = [
        "<h2>Summary</h2>",
        _table(summary_rows(summary, skip=("evaluations", "task", "config"))),
    ]
    settings = summary_rows({k: summary[k] for k in ("task", "config") if k in summary})
    parts.append(f"<details><summary>task and config</summary>{_table(settings)}</details>")
    scalars = _read_scalars(run / "robustify" / "scalars")
    starts = {k: v for k, v in scalars.items() if re.fullmatch(r"start_\d+", k)}
    if starts:
        fig, ax = plt.subplots(figsize=(5.5, 3.4))
        lengths = summary.get("demo_lengths", [])
        for name, (x, y) in sorted(starts.items(), key=lambda kv: int(kv[0].split("_")[1])):
            d = int(name.split("_")[1])
            n = lengths[d] if d < len(lengths) else "?"
            ax.plot(x, y, label=f"demo {d} (length {n})")
        ax.set_xlabel("frames")
        ax.set_ylabel("start point (demo step)")
        ax.set_title("backward curriculum")
        ax.legend(fontsize=7)
        fig.tight_layout()
        parts += ["<h2>Curriculum</h2>", _png(fig)]
    elif (run / "curriculum.png").exists():
        parts += ["<h2>Curriculum</h2>", _img((run / "curriculum.png").read_bytes(), "curriculum")]
    evaluations = summary.get("evaluations") or []
    if evaluations:
        points = {
            "mean score": (
                [e["frames"] for e in evaluations],
                [e["mean_score"] for e in evaluations],
            )
        }
        if "success_rate" in evaluations[-1]:
            points["success rate"] = (
                points["mean score"][0],
                [e["success_rate"] for e in evaluations],
            )
        parts += ["<h2>Evaluation</h2>", _curves(points, "evaluation from the true start")]
    others = {k: v for k, v in scalars.items() if k not in starts and len(v[0]) > 1}
    if others:
        parts += ["<h2>Training curves</h2>", _curves(dict(list(others.items())[:4]), "training")]
    if video:
        element, _ = _video_html(
            lambda p: video_of_checkpoint(run, p, episodes=1, max_steps=2000), out, video_file
        )
        parts += ["<h2>An episode of the policy</h2>", element]
    return parts


def _evaluation(run: Path) -> list[str]:
    from torchrl_goexplore.plot import plt

    summary = read_json(run / "summary.json")
    parts = ["<h2>Summary</h2>", _table(summary_rows(summary))]
    if summary.get("scores"):
        fig, ax = plt.subplots(figsize=(5, 3))
        ax.hist(summary["scores"], bins=20)
        ax.set_xlabel("episode score")
        ax.set_ylabel("episodes")
        fig.tight_layout()
        parts += ["<h2>Scores</h2>", _png(fig)]
    return parts


def build_report(
    run: str | Path, out: str | Path | None = None, video: bool = True, video_file: bool = False
) -> str:
    """The HTML page of a run folder (``out``: where the page goes, for ``video_file``)."""
    run = Path(run)
    out = Path(out) if out is not None else run / "report.html"
    kind = report_kind(run)
    if kind == "exploration":
        parts = _exploration(run, out, video, video_file)
    elif kind == "demos":
        parts = _demos(run, out, video, video_file)
    elif kind == "robustify":
        parts = _robustify(run, out, video, video_file)
    else:
        parts = _evaluation(run)
    title = f"{_title_kind(run, kind)} run {run.resolve().name}"
    head = (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f'<link rel="icon" href="data:,"><title>{html.escape(title)}</title>'
        f"<style>{_STYLE}</style></head><body>"
    )
    intro = f'<h1>{html.escape(title)}</h1><p class="note">{html.escape(str(run))}</p>'
    return head + intro + "\n".join(parts) + "</body></html>"


def write_report(
    run: str | Path,
    out: str | Path | None = None,
    video: bool = True,
    video_file: bool = False,
    overwrite: bool = False,
) -> Path:
    """Writes :func:`build_report` to ``out`` (default ``RUN/report.html``), whole or not at
    all; an existing page (or ``OUT.webm`` with ``video_file``) only with ``overwrite``.

    Raises:
        RunFolderError: ``out`` is a folder, or exists and ``overwrite`` is not given.
    """
    from torchrl_goexplore.runs import adopt, check_writable_file, staged_file

    if not Path(run).is_dir():
        raise ValueError(f"{run}: no such folder (give a run folder)")
    out = Path(out) if out is not None else Path(run) / "report.html"
    if video and video_file:
        check_writable_file(out.with_suffix(".webm"), overwrite)
    with staged_file(out, overwrite) as staging:
        page = build_report(run, out, video, video_file)
        staging.write_text(page, encoding="utf-8")

    for written in (out, out.with_suffix(".webm")):
        if written.exists():
            adopt(written)  # a page inside a run goes with it on --overwrite
    return out
