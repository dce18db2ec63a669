"""The corruption benchmark, one trial a file: every damaged file is refused by name."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

BENCHMARK = Path(__file__).parents[2] / "benchmarks" / "corruption.py"


def test_every_damaged_file_is_refused_naming_it(tmp_path):
    spec = importlib.util.spec_from_file_location("corruption", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("corruption", module)
    spec.loader.exec_module(module)
    result = module.main(["--trials", "1", "--out", str(tmp_path)])
    kinds = ("demonstrations", "robustify_checkpoint", "policy_explore_checkpoint")
    for kind in (*kinds, "exploration_checkpoint"):
        assert result[kind]["files"] >= 3, kind
        assert result[kind]["refused"] == result[kind]["trials"], result[kind]
