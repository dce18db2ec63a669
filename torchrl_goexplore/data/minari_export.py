"""Export of a demonstration buffer to a Minari dataset, for use outside this library.

Minari episodes hold ``T + 1`` observations; a demonstration stores ``s_0 .. s_{T-1}``, so
the final observation is recomputed by restoring the last step (RESTOREDEMO) and taking its
action once more.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from torchrl_goexplore.data.buffer import DemoBuffer
from torchrl_goexplore.data.demos import restore_demo

__all__ = ["export_minari"]


def _final_observation(env_fn: Callable[[], Any], demo: Any) -> Any:
    env = env_fn()
    env.reset(seed=0)
    restore_demo(env, demo, demo.batch_size[0] - 1)
    a = demo["action"][-1]
    obs, *_ = env.step(int(a) if a.dim() == 0 else a.numpy())
    env.close()
    return obs


def export_minari(
    buffer: DemoBuffer,
    dataset_id: str,
    env_fn: Callable[[], Any],
    datasets_path: str | os.PathLike,
    algorithm_name: str = "Go-Explore exploration phase",
) -> dict[str, Any]:
    """Writes every demonstration of ``buffer`` as one episode of a Minari dataset.

    Args:
        buffer: the demonstrations.
        dataset_id: a Minari id, ``"namespace/name-v0"`` style (e.g. ``"goexplore/mr-v0"``).
        env_fn: factory of the env the demonstrations were replayed in.
        datasets_path: folder of the Minari datasets (``MINARI_DATASETS_PATH``).

    Returns:
        ``{"dataset_id", "path", "episodes", "steps"}``.
    """
    os.environ["MINARI_DATASETS_PATH"] = str(Path(datasets_path).resolve())
    import minari
    from minari.data_collector.episode_buffer import EpisodeBuffer

    env = env_fn()
    obs_keys = (
        list(env.observation_space.spaces)
        if hasattr(env.observation_space, "spaces")
        else ["observation"]
    )
    episodes = []
    for i in range(buffer.num_demos):
        demo = buffer.demo(i)
        final = _final_observation(env_fn, demo)
        if len(obs_keys) == 1 and obs_keys[0] == "observation" and not isinstance(final, dict):
            observations = np.concatenate(
                [demo["observation"].numpy(), np.asarray(final)[None]], axis=0
            )
        else:
            observations = {
                k: np.concatenate([demo[k].numpy(), np.asarray(final[k])[None]], axis=0)
                for k in obs_keys
            }
        n = demo.batch_size[0]
        done = demo["done"].reshape(-1).numpy()
        episodes.append(
            EpisodeBuffer(
                id=i,
                observations=observations,
                actions=demo["action"].numpy(),
                rewards=demo["reward"].reshape(-1).numpy().tolist(),
                terminations=done.tolist(),
                truncations=[False] * n,
            )
        )
    dataset = minari.create_dataset_from_buffers(
        dataset_id,
        episodes,
        # the env's spec, wrappers included: Minari's recover_environment() rebuilds it
        env=getattr(env, "spec", None),
        action_space=env.action_space,
        observation_space=env.observation_space,
        algorithm_name=algorithm_name,
        data_format="hdf5",
    )
    env.close()
    return {
        "dataset_id": dataset_id,
        "path": os.environ["MINARI_DATASETS_PATH"],
        "episodes": int(dataset.total_episodes),
        "steps": int(dataset.total_steps),
    }
