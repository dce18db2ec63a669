"""The goal env step by step against a trace recorded before its bookkeeping was made faster.

``data/goal_env_trace.npz`` holds every goal entry of :func:`record_trace` (two exploring
envs and a SIL actor, seeded random actions, the archive updated after every step) as the
goal env of commit a215d6b wrote them; the faster bookkeeping (cached goal encodings, cells
on numpy, one cell computation per step) must write the same values, step by step.
Re-record with ``python tests/policy_explore/test_goal_env_trace.py OUT.npz``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from torchrl_goexplore.policy_explore import PolicyExploreConfig, make_cells, make_goal_env
from torchrl_goexplore.policy_explore.checkpoint import ACTION_KEY
from torchrl_goexplore.policy_explore.goals import PolicyArchive

TRACE = Path(__file__).parent / "data" / "goal_env_trace.npz"
STEPS = 300
#: The entries of each step's next state.
KEYS = (
    "goal_cell",
    "goal",
    "reward",
    "terminated",
    "truncated",
    "done",
    "exploring",
    "random_explore",
    "entropy_temperature",
    "executed_action",
    "final_goal",
    "return_attempt",
    "sil_mask",
    "demo_action",
    "demo_return",
    "goal_reward",
    "episode_score",
)
#: The entries of the root state after each step (a reset state where an episode ended).
ROOT_KEYS = ("goal_cell", "goal", "entropy_temperature", "random_explore", "final_goal")


def record_trace(steps: int = STEPS) -> dict[str, np.ndarray]:
    """Every entry of :data:`KEYS` (``next``) and :data:`ROOT_KEYS` (``root_``) per step."""
    torch.manual_seed(0)
    config = PolicyExploreConfig(
        num_envs=2, explore_patience=60, return_patience=40, explore_horizon=20
    )
    cells = make_cells(config.cells, config.env_id)
    archive = PolicyArchive(
        frames_per_step=4, score_key=("next", "episode_score"), action_key=ACTION_KEY
    )
    env = make_goal_env(config, archive, [], num_sil_envs=1, seed=3)
    gen = torch.Generator().manual_seed(1)
    td = env.reset()
    out: dict[str, list[np.ndarray]] = {}
    n = env.batch_size[0]
    for _ in range(steps):
        td["action"] = torch.randint(18, (n,), generator=gen)
        step, td = env.step_and_maybe_reset(td)
        for key in KEYS:
            out.setdefault(key, []).append(step["next", key].numpy().copy())
        for key in ROOT_KEYS:
            out.setdefault("root_" + key, []).append(td[key].numpy().copy())
        batch = step.unsqueeze(1)
        batch["cell"] = cells.cells(batch["ram"])
        batch["next", "cell"] = cells.cells(batch["next", "ram"])
        archive.update_from_batch(batch[: config.num_envs])
    env.close()
    return {key: np.stack(values) for key, values in out.items()}


@pytest.fixture(scope="module")
def traces() -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    with np.load(TRACE) as stored:
        recorded = {key: stored[key] for key in stored.files}
    return recorded, record_trace()


def test_trace_covers_the_episode_kinds(traces) -> None:
    recorded, _ = traces
    assert recorded["done"].sum() >= 20  # episodes end, envs reset
    assert recorded["truncated"].sum() >= 10  # the no-progress end
    assert recorded["exploring"].any() and recorded["random_explore"].any()
    assert (recorded["exploring"] & ~recorded["random_explore"]).any()  # policy exploration
    assert recorded["sil_mask"].any() and recorded["return_attempt"].any()
    assert (recorded["entropy_temperature"] > 1).any() and (recorded["goal_reward"] > 0).any()


@pytest.mark.parametrize("key", [*KEYS, *(f"root_{k}" for k in ROOT_KEYS)])
def test_goal_env_writes_the_recorded_entries(traces, key: str) -> None:
    recorded, now = traces
    assert now[key].dtype == recorded[key].dtype and now[key].shape == recorded[key].shape
    differ = np.flatnonzero(~(now[key] == recorded[key]).reshape(STEPS, -1).all(-1))
    assert len(differ) == 0, f"{key} differs first at step {differ[:1].tolist()}"


if __name__ == "__main__":
    np.savez_compressed(sys.argv[1], **record_trace())
