"""The package's layers: no import cycle, and every import points down the layers.

Each package may import its own modules and those of the packages before it in
:data:`LAYERS`; the three systems (exploration, robustification, policy-based Go-Explore)
never import one another; only the command line imports the reporting package, and
nothing imports the command line. Every import counts, those inside functions included.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[1] / "torchrl_goexplore"

#: Bottom to top: utilities, the shared layers, the systems, reporting, the command line.
LAYERS = (
    "seeds",
    "options",
    "runs",
    "extras",
    "loggers",
    "progress",
    "cells",
    "envs",
    "archive",
    "data",
    "plot",
    "modules",
    "objectives",
    "learning",
    "collectors",
    "tasks",
    "explore",
    "robustify",
    "policy_explore",
    "reporting",
    "cli",
)
SYSTEMS = ("explore", "robustify", "policy_explore")


def _module_name(path: Path, package: Path) -> str:
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, modules: set[str]) -> set[str]:
    """The ``torchrl_goexplore`` modules ``path`` imports (anywhere in the file): for
    ``from package import name``, the submodule ``name`` if it is one, else ``package``."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            subs = [f"{node.module}.{a.name}" for a in node.names]
            names = [m if m in modules else node.module for m in subs]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        out |= {n for n in names if n.split(".")[0] == "torchrl_goexplore"}
    return out


def _graph() -> dict[str, set[str]]:
    return _graph_of(PACKAGE)


@functools.cache
def _graph_of(package: Path) -> dict[str, set[str]]:
    """Module -> the package modules it imports (read once per package folder)."""
    files = {_module_name(p, package): p for p in package.rglob("*.py")}
    return {
        name: {m for m in _imports(path, set(files)) if m in files and m != name}
        for name, path in files.items()
    }


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_every_package_has_a_layer():
    packages = {_package(m) for m in _graph()} - {""}
    assert packages <= set(LAYERS), f"packages without a layer: {packages - set(LAYERS)}"


def test_no_import_cycles():
    graph = _graph()
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    cycles = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(path[path.index(nxt) :] + [nxt])
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, f"import cycles: {cycles}"


@pytest.mark.parametrize("package", LAYERS)
def test_imports_point_down_the_layers(package):
    rank = {p: i for i, p in enumerate(LAYERS)}
    wrong = []
    for module, imported in _graph().items():
        if _package(module) != package:
            continue
        for target in imported:
            other = _package(target)
            if other in ("", package):
                continue
            below = rank[other] < rank[package]
            between_systems = package in SYSTEMS and other in SYSTEMS
            if not below or between_systems:
                wrong.append(f"{module} imports {target}")
    assert not wrong, "imports against the layers:\n" + "\n".join(sorted(wrong))


def test_a_wrong_import_is_caught(tmp_path, monkeypatch):
    """The check reads real files: a robustify module importing exploration is flagged."""
    fake = tmp_path / "torchrl_goexplore"
    (fake / "robustify").mkdir(parents=True)
    (fake / "explore").mkdir()
    (fake / "robustify" / "bad.py").write_text("from torchrl_goexplore.explore import run\n")
    (fake / "explore" / "run.py").write_text("")
    monkeypatch.setattr(f"{__name__}.PACKAGE", fake)
    with pytest.raises(AssertionError, match="robustify.bad imports torchrl_goexplore.explore"):
        test_imports_point_down_the_layers("robustify")
