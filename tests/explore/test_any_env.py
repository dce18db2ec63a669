"""GoExploreCollector over TorchRL envs: GymEnv, SerialEnv / ParallelEnv, set_state envs.

Each exploration is checked by replaying stored cells' action sequences from the start in a
fresh env: the replay must end in the cell the archive holds, with the same return, which
only holds when every restore put the simulator exactly where the snapshot was taken.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import GymEnv, ParallelEnv, SerialEnv, TransformedEnv
from torchrl.envs.custom.pendulum import PendulumEnv

from torchrl_goexplore.cells import DONE_CELL, CellRepresentation
from torchrl_goexplore.envs import StateRestoreTransform
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.explore.env import make_exploration_env
from torchrl_goexplore.explore.kernel import ExplorationKernel
from torchrl_goexplore.tasks.montezuma import MontezumaCells

MR = "ALE/MontezumaRevenge-v5"


class TorsoCells(CellRepresentation):
    """Hopper: the torso's height (obs[0]) and angle (obs[1]) on a coarse grid."""

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        z = torch.floor(obs[..., 0].double() / 0.05).long()
        angle = torch.floor(obs[..., 1].double() / 0.1).long() + 100
        return z * 1000 + angle


class PendulumCells(CellRepresentation):
    in_key = "th"

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        # angles from -pi: keys from 100 up (negative keys would meet DONE_CELL)
        return torch.floor(obs.reshape(obs.shape[0], -1)[:, 0].double() / 0.3).long() + 100


class _PongRamCells(CellRepresentation):
    """Pong: one RAM byte (the ball's x) as the cell."""

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        return obs.reshape(obs.shape[0], -1)[:, 49].long()


def hopper() -> GymEnv:
    return GymEnv("Hopper-v5")


def restoring_hopper() -> TransformedEnv:
    return TransformedEnv(GymEnv("Hopper-v5"), StateRestoreTransform(snapshot_on_step=True))


def _replay_gym(env: GymEnv, actions: np.ndarray, seed: int) -> tuple[TensorDict, float]:
    env.set_seed(seed)
    td = env.reset()
    total = 0.0
    for a in actions:
        td = env.step(td.set("action", torch.as_tensor(a)))
        total += float(td["next", "reward"])
        td = td["next"]
    return td, total


def _check_replays(collector, make_env, cells, seed=0, count=5):
    """Replays the ``count`` longest stored trajectories; returns how many were checked."""
    archive = collector.archive
    rows = [r for r in np.argsort(-archive.length) if archive.cells[r] != DONE_CELL][:count]
    env = make_env()
    try:
        for row in rows:
            cell = int(archive.cells[row])
            actions, rewards = archive.actions_and_rewards(cell)
            last, total = _replay_gym(env, actions, seed)
            assert int(cells(last.unsqueeze(0))[0]) == cell
            assert total == pytest.approx(float(rewards.sum(dtype=np.float64)), abs=1e-6)
    finally:
        env.close()
    return len(rows)


def test_gymenv_factory_explores_and_replays():
    cells = TorsoCells()
    c = GoExploreCollector(
        hopper, cell_repr=cells, frames_per_batch=60, steps=20, frames_per_step=1, seed=0
    )
    try:
        for _ in range(8):
            batch = c.step()
        assert batch.shape == (3, 20) and batch["action"].shape == (3, 20, 3)
        assert len(c.archive) > 10
        assert _check_replays(c, hopper, cells) == 5
    finally:
        c.close()


def test_serial_env_of_restoring_sub_envs_runs_cells_in_turns():
    cells = TorsoCells()

    def serial():
        return SerialEnv(2, restoring_hopper)

    # 5 cells an iteration on 2 entries: turns of 2, 2 and 1
    c = GoExploreCollector(
        serial, cell_repr=cells, frames_per_batch=75, steps=15, frames_per_step=1, seed=0
    )
    try:
        assert c._workers.workers[0].kernel.restore is None  # snapshots come from the steps
        for _ in range(6):
            batch = c.step()
        assert batch.shape == (5, 15)
        assert batch["collector", "mask"][:, 0].all()  # every rollout took its first step
        assert len(c.archive) > 3
        assert _check_replays(c, hopper, cells) == 5
    finally:
        c.close()


def test_parallel_env_explores():
    cells = TorsoCells()
    c = GoExploreCollector(
        lambda: ParallelEnv(2, restoring_hopper, mp_start_method="spawn"),
        cell_repr=cells,
        frames_per_batch=40,
        steps=10,
        frames_per_step=1,
        seed=0,
    )
    try:
        for _ in range(3):
            c.step()
        assert _check_replays(c, hopper, cells, count=3) == 3
    finally:
        c.close()


def test_gymenv_atari_with_one_hot_actions():
    def mr():
        return GymEnv(MR, obs_type="ram", frame_skip=4, repeat_action_probability=0.0)

    c = GoExploreCollector(mr, cell_repr=MontezumaCells(), frames_per_batch=40, steps=20, seed=0)
    try:
        batch = c.step()
        # GymEnv encodes Discrete(18) one-hot: each action has exactly one 1
        assert batch["action"].shape == (2, 20, 18)
        taken = batch["action"][batch["collector", "mask"]]
        assert (taken.sum(-1) == 1).all()
        actions, _ = c.archive.actions_and_rewards(int(c.archive.cells[-1]))
        assert actions.shape[1:] == (18,)
    finally:
        c.close()


def test_set_state_env_explores():
    c = GoExploreCollector(
        PendulumEnv, cell_repr=PendulumCells(), frames_per_batch=30, steps=10,
        frames_per_step=1, seed=0,
    )  # fmt: skip
    try:
        for _ in range(5):
            c.step()
        archive = c.archive
        assert len(archive) > 2
        # restore + replay: the stored snapshot holds the state the actions lead to
        row = int(np.argmax(archive.length))
        actions, _ = archive.actions_and_rewards(int(archive.cells[row]))
        env = TransformedEnv(PendulumEnv(), StateRestoreTransform())
        env.set_seed(0)
        td = env.reset()
        for a in actions:
            td = env.step(td.set("action", torch.as_tensor(a)))["next"]
        assert int(PendulumCells()(td.unsqueeze(0))[0]) == int(archive.cells[row])
    finally:
        c.close()


def test_lambda_factory_travels_to_worker_processes():
    cells = TorsoCells()
    c = GoExploreCollector(
        lambda: GymEnv("Hopper-v5"), cell_repr=cells, frames_per_batch=40, steps=10,
        frames_per_step=1, num_workers=2, seed=0,
    )  # fmt: skip
    try:
        for _ in range(3):
            c.step()
        assert _check_replays(c, hopper, cells, count=3) == 3
    finally:
        c.close()


def test_an_env_instance_explores_in_process_only():
    env = GymEnv("Hopper-v5")
    with pytest.raises(TypeError, match="factory"):
        GoExploreCollector(env, cell_repr=TorsoCells(), frames_per_batch=20, steps=10,
                           num_workers=2)  # fmt: skip
    c = GoExploreCollector(env, cell_repr=TorsoCells(), frames_per_batch=20, steps=10,
                           frames_per_step=1)  # fmt: skip
    try:
        assert c.step().shape == (2, 10)
    finally:
        c.close()


def test_batched_env_without_snapshots_is_refused():
    with pytest.raises(TypeError, match="snapshot_on_step=True"):
        make_exploration_env(lambda: SerialEnv(2, hopper))


def test_factory_of_something_else_is_refused():
    with pytest.raises(TypeError, match="TorchRL EnvBase or a gymnasium Env"):
        make_exploration_env(lambda: 3)


def test_kernel_results_of_turns_keep_the_order_of_snapshots():
    """Four rollouts on a 1-entry env: results come back in the order they were sent."""
    kernel = ExplorationKernel(hopper, TorsoCells(), num_envs=4, seed=0, env_seed=0)
    try:
        cell, snap, _, _, frames = kernel.start_cell()
        assert frames == 1  # a MuJoCo step is one frame
        out = kernel.run([snap] * 4, np.zeros(4), np.zeros(4, dtype=np.int64), 5)
        assert out["actions"].shape == (4, 5, 3) and out["valid"][:, 0].all()
        assert set(out["cand_env"].tolist()) <= {0, 1, 2, 3}
        # each rollout took its own actions (turns did not overwrite one another)
        assert len({out["actions"][i, 0].tobytes() for i in range(4)}) == 4
    finally:
        kernel.close()


def test_a_transformed_env_gets_its_restore_transform_next_to_the_base_env():
    from torchrl.envs import GymWrapper, StepCounter

    from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells

    def corridor():
        env = GymWrapper(CodeCorridorEnv(length=5), categorical_action_encoding=True)
        return TransformedEnv(env, StepCounter())

    explored = make_exploration_env(corridor)
    transforms = list(explored.env.transform)
    assert isinstance(transforms[0], StateRestoreTransform) and explored.restore is transforms[0]
    c = GoExploreCollector(corridor, cell_repr=CorridorCells(), frames_per_batch=20, steps=10,
                           frames_per_step=1, total_frames=60)  # fmt: skip
    try:
        batches = list(c)
        assert len(batches) >= 1 and c.frames >= 60
        assert len(c.archive) > 1  # restored and explored through the user's transforms
    finally:
        c.close()


def test_a_sticky_action_env_is_warned_about():
    from torchrl_goexplore.envs.atari import make_atari

    def sticky():
        return GymEnv(MR, obs_type="ram", frame_skip=4)  # the v5 default: 0.25

    with pytest.warns(UserWarning, match="sticky actions"):
        make_exploration_env(sticky)
    with pytest.warns(UserWarning, match="repeat_action_probability=0.0"):
        make_exploration_env(lambda: make_atari(MR, repeat_action_probability=0.25))


def test_domain_cells_on_an_env_without_ram_say_what_they_read():
    def pixels():
        return GymEnv(MR, frame_skip=4, repeat_action_probability=0.0)

    with pytest.raises(KeyError, match="console RAM .* obs_type='ram'.*'pixels'"):
        GoExploreCollector(pixels, cell_repr=MontezumaCells(), frames_per_batch=20, steps=10)


# -- the frames a step counts come from the env ---------------------------------------------
@pytest.mark.parametrize(
    ("make_env", "frames"),
    [
        (lambda: GymEnv("ALE/Pong-v5", frame_skip=4, repeat_action_probability=0.0), 4),
        (lambda: GymEnv("ALE/Pong-v5", frame_skip=2, repeat_action_probability=0.0), 2),
        (lambda: GymEnv("Hopper-v5"), 1),
        (lambda: GymEnv("Hopper-v5", frame_skip=3), 3),
    ],
)
def test_frames_per_step_is_read_from_the_env(make_env, frames):
    explored = make_exploration_env(make_env)
    try:
        assert explored.frames_per_step == frames
    finally:
        explored.env.close()


def test_the_collector_counts_the_envs_frames():
    from torchrl_goexplore.envs import AtariExploreEnvFactory

    collector = GoExploreCollector(
        AtariExploreEnvFactory("ALE/Pong-v5", obs_type="ram"),
        cell_repr=_PongRamCells(),
        frames_per_batch=20,
        steps=10,
        total_frames=80,
        seed=0,
    )
    try:
        assert collector.frames_per_step == 4
        batch = next(iter(collector))
        assert collector.frames == 4 * int(batch["collector", "mask"].sum())
    finally:
        collector.shutdown()


def test_len_is_refused_with_the_reason():
    collector = GoExploreCollector(
        hopper, cell_repr=TorsoCells(), frames_per_batch=20, steps=10, total_frames=40, seed=0
    )
    try:
        with pytest.raises(TypeError, match="depend on how often episodes end"):
            len(collector)
    finally:
        collector.shutdown()
