"""check_env_specs on every env the library builds and on torchrl envs with the transform."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import GymEnv, GymWrapper, ParallelEnv, SerialEnv, TransformedEnv
from torchrl.envs.custom.pendulum import PendulumEnv
from torchrl.envs.utils import check_env_specs

from torchrl_goexplore.envs import (
    AtariExploreEnvFactory,
    BatchedGymEnv,
    CodeCorridorEnv,
    FetchExploreEnvFactory,
    StateRestoreTransform,
)
from torchrl_goexplore.learning import PPOConfig

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@dataclass
class _Factory:
    """A picklable builder of a torchrl GymEnv with the transform (for ParallelEnv)."""

    env_id: str
    snapshot_on_step: bool

    def __call__(self) -> TransformedEnv:
        kwargs = {}
        if self.env_id.startswith("ALE/"):
            kwargs = dict(obs_type="ram", frame_skip=4, repeat_action_probability=0.0)
        if self.env_id.startswith("Fetch"):
            import gymnasium_robotics

            gym.register_envs(gymnasium_robotics)
        return TransformedEnv(
            GymEnv(self.env_id, **kwargs),
            StateRestoreTransform(snapshot_on_step=self.snapshot_on_step),
        )


GYM_IDS = ["ALE/MontezumaRevenge-v5", "FetchPickAndPlace-v4", "Hopper-v5"]
ON_STEP = [False, True]


# -- the example: default GymEnv settings ----------------------------------------
@pytest.mark.parametrize("snapshot_on_step", ON_STEP)
def test_gymenv_montezuma_default_settings(snapshot_on_step):
    env = TransformedEnv(
        GymEnv("ALE/MontezumaRevenge-v5"), StateRestoreTransform(snapshot_on_step=snapshot_on_step)
    )
    check_env_specs(env)
    declared = "sim_state" in env.state_spec.keys() and "sim_state" in env.observation_spec.keys()
    assert declared == snapshot_on_step
    env.close()


@pytest.mark.parametrize("snapshot_on_step", ON_STEP)
@pytest.mark.parametrize("env_id", GYM_IDS)
def test_gymenv(env_id, snapshot_on_step):
    env = _Factory(env_id, snapshot_on_step)()
    check_env_specs(env)
    env.close()


@pytest.mark.parametrize("snapshot_on_step", ON_STEP)
@pytest.mark.parametrize("env_id", GYM_IDS)
def test_serial_env(env_id, snapshot_on_step):
    env = SerialEnv(2, _Factory(env_id, snapshot_on_step))
    check_env_specs(env)
    env.close()


@pytest.mark.parametrize("snapshot_on_step", ON_STEP)
def test_parallel_env_hopper(snapshot_on_step):
    env = ParallelEnv(2, _Factory("Hopper-v5", snapshot_on_step), mp_start_method="fork")
    check_env_specs(env)
    env.close()


def test_parallel_env_ale_per_step_snapshots_restore():
    env = ParallelEnv(2, _Factory("ALE/Pong-v5", True), mp_start_method="fork")
    env.set_seed(0)
    data = env.rollout(6, break_when_any_done=False)
    snap = data["next", "sim_state"][:, 2]
    later = data["next", "observation"][:, 3:]
    restored = env.reset(TensorDict({"sim_state": snap}, [2]))
    assert torch.equal(restored["observation"], data["next", "observation"][:, 2])
    td = restored
    for t in range(3):
        td = td.set("action", data["action"][:, 3 + t])
        td = env.step(td)
        assert torch.equal(td["next", "observation"], later[:, t])
        td = env.step_mdp(td)
    env.close()


def test_serial_env_hopper_per_step_snapshots_restore():
    env = SerialEnv(2, _Factory("Hopper-v5", True))
    env.set_seed(0)
    data = env.rollout(8, break_when_any_done=False)
    snap = data["next", "sim_state"][:, 3]
    restored = env.reset(TensorDict({"sim_state": snap}, [2]))
    assert torch.equal(restored["observation"], data["next", "observation"][:, 3])
    td = restored
    for t in range(4):
        td = env.step(td.set("action", data["action"][:, 4 + t]))
        assert torch.equal(td["next", "observation"], data["next", "observation"][:, 4 + t])
        assert torch.equal(td["next", "reward"], data["next", "reward"][:, 4 + t])
        td = env.step_mdp(td)
    env.close()


def test_batched_torchrl_env_outside_the_transform_is_refused():
    env = TransformedEnv(SerialEnv(2, lambda: GymEnv("Hopper-v5")), StateRestoreTransform())
    with pytest.raises(TypeError, match="put it in each sub-env"):
        env.reset()


# -- the library's own envs --------------------------------------------------------------
LIBRARY_ENVS = {
    "atari": lambda: BatchedGymEnv(AtariExploreEnvFactory("ALE/MontezumaRevenge-v5"), 2, seed=0),
    "atari-pixels": lambda: BatchedGymEnv(
        AtariExploreEnvFactory("ALE/Pong-v5", obs_type="grayscale"), 2, seed=0
    ),
    "fetch": lambda: BatchedGymEnv(FetchExploreEnvFactory("FetchPickAndPlace-v4"), 2, seed=0),
    "corridor": lambda: BatchedGymEnv(lambda: CodeCorridorEnv(length=5), 3, seed=0),
}


@pytest.mark.parametrize("name", ["atari", "fetch", "corridor"])
def test_batched_gym_env_alone(name):
    check_env_specs(LIBRARY_ENVS[name]())


@pytest.mark.parametrize(
    "name, snapshot_on_step",
    [(name, False) for name in LIBRARY_ENVS]
    + [("atari", True), ("fetch", True), ("corridor", True)],
)
def test_batched_gym_env_with_transform(name, snapshot_on_step):
    # with the default settings this is the env the exploration collector steps
    env = TransformedEnv(
        LIBRARY_ENVS[name](), StateRestoreTransform(snapshot_on_step=snapshot_on_step)
    )
    check_env_specs(env)
    env.close()


@pytest.mark.parametrize("snapshot_on_step", ON_STEP)
@pytest.mark.parametrize(
    "factory",
    [
        AtariExploreEnvFactory("ALE/MontezumaRevenge-v5"),
        FetchExploreEnvFactory("FetchPickAndPlace-v4"),
        lambda: CodeCorridorEnv(length=5),
    ],
    ids=["atari", "fetch", "corridor"],
)
def test_factories_behind_gym_wrapper(factory, snapshot_on_step):
    env = TransformedEnv(
        GymWrapper(factory(), categorical_action_encoding=True),
        StateRestoreTransform(snapshot_on_step=snapshot_on_step),
    )
    check_env_specs(env)


@pytest.mark.parametrize("snapshot_on_step", ON_STEP)
def test_tensor_state_env(snapshot_on_step):
    env = TransformedEnv(PendulumEnv(), StateRestoreTransform(snapshot_on_step=snapshot_on_step))
    check_env_specs(env)


def test_robustify_env_stacks_on_the_corridor():
    from torchrl_goexplore.data import ArchiveTrajectory, replay_demonstration
    from torchrl_goexplore.robustify import RobustifyConfig, RobustifyTask
    from torchrl_goexplore.robustify.single_env import make_eval_env, make_train_env

    task = RobustifyTask("corridor", "corridor", corridor={"length": 6})
    code = task.gym_env().code.copy()
    rewards = np.zeros(len(code))
    rewards[-1] = 1.0
    demo = replay_demonstration(
        task.gym_env, ArchiveTrajectory(code, rewards, 1.0), gamma=0.99, snapshot_every=1
    )
    cfg = RobustifyConfig(
        num_envs=2, num_sil_envs=1, seed=0, ppo=PPOConfig(rollout_len=16)
    ).resolved(task)
    starts, virtual = torch.full((1,), 3), torch.zeros(1)
    check_env_specs(make_train_env(task, [demo], starts, virtual, cfg))
    check_env_specs(make_train_env(task, [demo], starts, virtual, cfg, role="sil"))
    check_env_specs(make_eval_env(task, cfg))


# -- the default mode writes and declares nothing: rollouts carry no snapshots -----------
def test_default_mode_rollouts_carry_no_snapshot():
    env = TransformedEnv(GymEnv("Hopper-v5"), StateRestoreTransform())
    check_env_specs(env)
    env.set_seed(0)
    data = env.rollout(4)
    assert "sim_state" not in data.keys(True, True)
    assert "sim_state" not in data["next"].keys()
    snap = env.transform.snapshot()
    env.rollout(3)
    env.transform.restore_at_reset(snap)
    restored = env.reset()
    assert torch.equal(restored["observation"], data[-1]["next", "observation"])
    assert "sim_state" not in restored.keys()


def test_snapshots_given_twice_are_refused():
    env = TransformedEnv(LIBRARY_ENVS["corridor"](), StateRestoreTransform(snapshot_on_step=True))
    snap = env.reset()["sim_state"]
    env.transform.restore_at_reset(snap)
    with pytest.raises(ValueError, match="snapshots twice"):
        env.reset(TensorDict({"sim_state": snap}, [3]))
