"""The kernel's two steppers explore alike: numpy steps of the batched env and TorchRL's."""

import numpy as np
import pytest
import torch

from torchrl_goexplore.cells import CellRepresentation
from torchrl_goexplore.envs import AtariExploreEnvFactory
from torchrl_goexplore.explore.kernel import ExplorationKernel
from torchrl_goexplore.explore.policies import RepeatedRandomDiscretePolicy
from torchrl_goexplore.tasks.montezuma import MontezumaCells

MR = "ALE/MontezumaRevenge-v5"


class _ShiftedCells(CellRepresentation):
    """Cells with their own ``__call__``: the kernel must step them through TorchRL."""

    def __call__(self, tensordict):
        obs = tensordict.get(("next", "observation"), None)
        return self.cells(tensordict.get("observation") if obs is None else obs)

    def cells(self, obs):
        return obs[..., 0].long()


def _explore(kernel, iterations=3, steps=30):
    """Three iterations from the start snapshot and from the cells found."""
    cell, snap, _ = kernel.start()
    kernel.sync([(cell, 0.0, 0)], reset=True)
    snaps, out = [snap] * kernel.num_envs, []
    for _ in range(iterations):
        result = kernel.run(snaps, np.zeros(len(snaps)), np.zeros(len(snaps), np.int64), steps)
        out.append(result)
        found = [s for s in result["cand_snapshots"] if s] or [snap]
        snaps = [found[i % len(found)] for i in range(kernel.num_envs)]
    return out


@pytest.mark.parametrize("keep_observations", [False, True])
def test_array_steps_match_tensordict_steps(keep_observations):
    def kernel():
        return ExplorationKernel(
            AtariExploreEnvFactory(MR),
            MontezumaCells(),
            num_envs=6,
            seed=5,
            env_seed=0,
            keep_observations=keep_observations,
        )

    fast, slow = kernel(), kernel()
    assert fast._array_env is not None
    slow._array_env = None  # TorchRL's step of the same env
    try:
        for a, b in zip(_explore(fast), _explore(slow)):
            assert a.keys() == b.keys()
            for key in a:
                if key in ("observations", "policy_outputs", "pool"):
                    assert repr(a[key]) == repr(b[key])
                elif key == "cand_snapshots":
                    assert a[key] == b[key]
                else:
                    np.testing.assert_array_equal(a[key], b[key], err_msg=key)
            assert a["steps"] > 0
    finally:
        fast.close()
        slow.close()


def test_discrete_draws_match_torch_forward():
    from tensordict import TensorDict

    make = lambda: RepeatedRandomDiscretePolicy(  # noqa: E731
        18, 0.9, 7, torch.Generator().manual_seed(3)
    )
    by_td, by_array = make(), make()
    td, prev = TensorDict({}, [7]), None
    for _ in range(50):
        td = by_td(td)
        prev = by_array.draw_array(7, prev)
        np.testing.assert_array_equal(td["action"].numpy(), prev)


def test_other_paths_step_through_torchrl():
    own_call = ExplorationKernel(AtariExploreEnvFactory(MR), _ShiftedCells(), num_envs=2)
    try:
        assert own_call._array_env is None
        assert _explore(own_call, iterations=1, steps=5)[0]["steps"] > 0
    finally:
        own_call.close()
