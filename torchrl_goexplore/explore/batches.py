"""The workers' results of an exploration iteration, merged, and the batch it yields.

A worker returns numpy arrays of its share of the cells (:class:`~torchrl_goexplore.explore.
kernel.ExplorationKernel`); :func:`merge_results` joins them in worker order and
:func:`exploration_batch` lays the rollouts out as a TorchRL collector's batch: at the root
what each action was taken in (and what a learned policy wrote there), under ``"next"``
what followed, under ``"collector"`` the mask of the steps taken and the trajectory ids.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase

__all__ = ["exploration_batch", "merge_results"]

_ROLLOUT_ARRAYS = ("actions", "rewards", "cells", "valid", "done", "terminated")
_CANDIDATE_ARRAYS = ("cand_step", "cand_cell", "cand_score", "cand_length")


def merge_results(results: list[dict[str, Any]]) -> dict[str, Any]:
    """The workers' results as one: rollouts stacked, candidates' env indices offset to the
    merged rollouts, frame-pool samples and observations (where kept) joined."""
    out: dict[str, Any] = {
        name: np.concatenate([r[name] for r in results]) for name in _ROLLOUT_ARRAYS
    }
    envs, snaps, pools = [], [], []
    offset = 0
    for r in results:
        envs.append(r["cand_env"] + offset)
        snaps.extend(r["cand_snapshots"])
        offset += len(r["rewards"])
        if r["pool"] is not None:
            pools.append(r["pool"])
    out["cand_env"] = np.concatenate(envs)
    for name in _CANDIDATE_ARRAYS:
        out[name] = np.concatenate([r[name] for r in results])
    out["cand_snapshots"] = snaps
    out["pool"] = np.concatenate(pools) if pools else None
    out["policy_outputs"] = {
        k: np.concatenate([r["policy_outputs"][k] for r in results])
        for k in results[0]["policy_outputs"]
    }
    out["observations"] = None
    if results[0]["observations"] is not None:
        firsts = [r["observations"][0] for r in results]
        nexts = [r["observations"][1] for r in results]
        out["observations"] = (
            {k: np.concatenate([f[k] for f in firsts]) for k in firsts[0]},
            {k: np.concatenate([n[k] for n in nexts]) for k in nexts[0]},
        )
    return out


def exploration_batch(
    batch: dict[str, Any], start_cells: np.ndarray, first_traj_id: int
) -> TensorDictBase:
    """A ``TensorDict[num_cells, steps]`` of the merged rollouts.

    Args:
        batch: :func:`merge_results`, with ``start_scores`` (the selected cells' scores
            before this iteration's update).
        start_cells: the cell each rollout started from.
        first_traj_id: the trajectory id of the first rollout (the others follow).

    A rollout that the step budget cuts ends ``truncated``, one whose episode ended
    ``terminated`` (or ``truncated`` by the env's time limit).
    """
    b, steps = batch["rewards"].shape
    valid = batch["valid"]
    next_cells = batch["cells"]
    cells = np.concatenate([start_cells[:, None], next_cells[:, :-1]], axis=1)
    score = batch["start_scores"][:, None] + np.cumsum(batch["rewards"], axis=1, dtype=np.float64)
    done = batch["done"]
    # a rollout the step budget cuts is abandoned by the collector: truncated, as a
    # TorchRL collector marks the end of a trajectory it will not continue
    last = valid.sum(1) - 1
    cut = np.zeros_like(done)
    ends = np.flatnonzero((last >= 0) & ~done[np.arange(b), np.maximum(last, 0)])
    cut[ends, last[ends]] = True
    terminated = batch["terminated"]
    truncated = (done & ~terminated) | cut
    traj_ids = first_traj_id + np.arange(b)
    # the states actions are taken from are never done (TorchRL's layout)
    not_done = torch.zeros(b, steps, 1, dtype=torch.bool)
    td = TensorDict(
        {
            "action": torch.from_numpy(batch["actions"]),
            "done": not_done,
            "terminated": not_done.clone(),
            "truncated": not_done.clone(),
            "cell": torch.from_numpy(cells),
            "start_cell": torch.from_numpy(start_cells).unsqueeze(-1).expand(b, steps),
            "next": {
                "reward": torch.from_numpy(batch["rewards"]).unsqueeze(-1),
                "done": torch.from_numpy(done | cut).unsqueeze(-1),
                "terminated": torch.from_numpy(terminated).unsqueeze(-1),
                "truncated": torch.from_numpy(truncated).unsqueeze(-1),
                "cell": torch.from_numpy(next_cells),
                "score": torch.from_numpy(score),
            },
            "collector": {
                "mask": torch.from_numpy(valid),
                "traj_ids": torch.from_numpy(traj_ids).unsqueeze(-1).expand(b, steps),
            },
        },
        batch_size=[b, steps],
    )
    for key, values in batch["policy_outputs"].items():
        td.set(key, torch.from_numpy(values))
    if batch.get("observations") is not None:
        first, nxt = batch["observations"]
        for key, values in nxt.items():
            before = np.concatenate([first[key][:, None], values[:, :-1]], axis=1)
            td.set(key, torch.from_numpy(before))
            td.set(("next", key), torch.from_numpy(values))
    return td
