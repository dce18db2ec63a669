"""Shared fixtures: a scripted Fetch pick-and-place trajectory (no exploration needed)."""

import numpy as np
import pytest

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.envs import FetchExploreEnvFactory


def scripted_fetch_actions(seed: int = 0, noise: float = 0.0, max_steps: int = 200):
    """Actions of a scripted grasp-and-carry controller that succeeds on FetchPickAndPlace.

    Returns the actions up to and including the step that puts the object at the goal.
    """
    rng = np.random.default_rng(seed + 1000)
    env = FetchExploreEnvFactory(seed=seed)()
    obs, _ = env.reset()
    actions = []
    closed_for = 0
    for _ in range(max_steps):
        o, goal = obs["observation"], obs["desired_goal"]
        grip, obj = o[:3], o[3:6]
        above = obj + np.array([0.0, 0.0, 0.04])
        if closed_for == 0 and np.linalg.norm(grip[:2] - obj[:2]) > 0.01:
            target, finger = above, 1.0
        elif closed_for == 0 and grip[2] - obj[2] > 0.01:
            target, finger = obj, 1.0
        elif closed_for < 4:
            target, finger = obj, -1.0
            closed_for += 1
        else:
            target, finger = goal, -1.0
        move = np.clip(10.0 * (target - grip), -1.0, 1.0)
        action = np.append(move, finger) + noise * rng.normal(size=4)
        action = np.clip(action, -1.0, 1.0).astype(np.float32)
        actions.append(action)
        obs, reward, terminated, _, _ = env.step(action)
        if terminated:
            env.close()
            return np.stack(actions)
    env.close()
    raise RuntimeError("the scripted controller did not succeed")


@pytest.fixture(scope="session")
def fetch_success_archive():
    """An archive holding three successful Fetch trajectories (seed 0), like exploration's."""
    archive = Archive(action_shape=(4,), action_dtype=np.float32)
    archive.add_start(1, b"")
    for noise in (0.0, 0.2, 0.4):
        acts = scripted_fetch_actions(0, noise)
        rewards = np.zeros(len(acts))
        rewards[-1] = 1.0
        entry = archive.log.append_chain(-1, acts, rewards)
        archive.add_finished(entry, 1.0, len(acts))
    return archive
