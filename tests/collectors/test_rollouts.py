"""RolloutCollector: lock-step TorchRL collectors in worker processes and Ray actors."""

import sys

import cloudpickle
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.envs import GymEnv, Transform, TransformedEnv
from torchrl.envs.utils import RandomPolicy

from torchrl_goexplore.collectors import RolloutCollector, WorkerError
from torchrl_goexplore.collectors.ray_cluster import init_ray

# the workers unpickle this module's env factories and transforms by value
cloudpickle.register_pickle_by_value(sys.modules[__name__])


class AddOffset(Transform):
    """Adds the current value of a tensor the driver owns to the reward."""

    def __init__(self, offset: torch.Tensor) -> None:
        super().__init__(in_keys=["reward"], out_keys=["reward"])
        self.offset = offset

    def _apply_transform(self, reward: torch.Tensor) -> torch.Tensor:
        return reward + self.offset


class OffsetEnvFactory:
    def __init__(self, offset: torch.Tensor) -> None:
        self.offset = offset

    def __call__(self) -> TransformedEnv:
        return TransformedEnv(GymEnv("CartPole-v1"), AddOffset(self.offset))


class Greedy(nn.Module):
    """The one-hot action of the largest logit (CartPole's action spec is one-hot)."""

    def forward(self, logits: torch.Tensor) -> torch.Tensor:
        return nn.functional.one_hot(logits.argmax(-1), 2)


def _cartpole():
    return GymEnv("CartPole-v1")


def _random_collector(backend, seed=3):
    policy = RandomPolicy(_cartpole().action_spec)
    return RolloutCollector(
        [_cartpole, _cartpole], policy, frames_per_batch=[12, 20], backend=backend, seed=seed
    )


def _batches(collector, n):
    iterator = iter(collector)
    try:
        return [next(iterator) for _ in range(n)]
    finally:
        collector.shutdown()


def test_batches_are_the_workers_batches_concatenated():
    first, second = _batches(_random_collector("process"), 2)
    assert first.shape == (32,) and second.shape == (32,)
    assert ("next", "reward") in first.keys(True)
    # worker 0's 12 steps, then worker 1's 20, each worker numbering its own trajectories
    traj = first["collector", "traj_ids"]
    assert traj[0] == 0 and traj[12] == 0 and (traj[:12] <= traj[11]).all()
    # seeded: a second collector with the same seed collects the same actions
    again, _ = _batches(_random_collector("process"), 2)
    torch.testing.assert_close(first["action"], again["action"])


def test_shared_tensors_reach_the_workers_with_every_batch():
    offset = torch.zeros(())
    collector = RolloutCollector(
        [OffsetEnvFactory(offset), OffsetEnvFactory(offset)],
        RandomPolicy(_cartpole().action_spec),
        frames_per_batch=[8, 8],
        shared={"offset": offset},
    )
    try:
        iterator = iter(collector)
        assert (next(iterator)["next", "reward"] == 1.0).all()
        offset.fill_(10.0)
        assert (next(iterator)["next", "reward"] == 11.0).all()
    finally:
        collector.shutdown()


def test_the_workers_act_with_the_latest_weights():
    actor = TensorDictSequential(
        TensorDictModule(nn.Linear(4, 2), in_keys=["observation"], out_keys=["logits"]),
        TensorDictModule(Greedy(), in_keys=["logits"], out_keys=["action"]),
    )
    collector = RolloutCollector([_cartpole], actor, frames_per_batch=[16])
    try:
        iterator = iter(collector)
        next(iterator)
        weights = TensorDict.from_module(actor).clone()
        weights.zero_()
        weights["module", "0", "module", "bias"] = torch.tensor([0.0, 1.0])
        collector.update_policy_weights_(weights)
        batch = next(iterator)
        assert (batch["action"].argmax(-1) == 1).all()
        torch.testing.assert_close(batch["logits"], torch.tensor([0.0, 1.0]).expand(16, 2))
    finally:
        collector.shutdown()


def test_bad_arguments_are_named():
    policy = RandomPolicy(_cartpole().action_spec)
    with pytest.raises(ValueError, match="backend must be one of"):
        RolloutCollector([_cartpole], policy, frames_per_batch=[8], backend="mpi")
    with pytest.raises(ValueError, match="one entry per env factory"):
        RolloutCollector([_cartpole], policy, frames_per_batch=[8, 8])
    with pytest.raises(ValueError, match="at least one env factory"):
        RolloutCollector([], policy, frames_per_batch=[])
    with pytest.raises(TypeError, match=r"shared\['rng'\] must be a tensor or have state_dict"):
        RolloutCollector([_cartpole], policy, frames_per_batch=[8], shared={"rng": 3})


def test_a_failing_worker_raises_with_its_traceback():
    collector = RolloutCollector(
        [lambda: GymEnv("NoSuchEnv-v0")],
        RandomPolicy(_cartpole().action_spec),
        frames_per_batch=[8],
        worker_timeout=120.0,
    )
    try:
        with pytest.raises(WorkerError, match="worker 0") as err:
            next(iter(collector))
        assert "NoSuchEnv" in str(err.value)
    finally:
        collector.shutdown()


def test_ray_actors_collect_like_local_processes():
    ray = pytest.importorskip("ray", reason="the Ray backend needs the 'ray' extra")
    init_ray(None, 2)
    try:
        local = _batches(_random_collector("process"), 2)
        remote = _batches(_random_collector("ray"), 2)
        for a, b in zip(local, remote, strict=True):
            torch.testing.assert_close(a["action"], b["action"])
            torch.testing.assert_close(a["next", "observation"], b["next", "observation"])
        assert ray.is_initialized()  # the collector leaves a Ray it did not start
    finally:
        ray.shutdown()
