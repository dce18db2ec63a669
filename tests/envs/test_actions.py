"""ActionPerturbation: the per-env sticky actions and noise of StochasticActions."""

import numpy as np
import pytest

from torchrl_goexplore.envs.actions import ActionPerturbation


def test_sticks_only_on_policy_steps():
    perturb = ActionPerturbation(sticky_prob=1.0)
    assert perturb(np.array(1), policy_step=True).item() == 1
    assert perturb(np.array(2), policy_step=False).item() == 2  # a replay: as given
    assert perturb(np.array(3), policy_step=True).item() == 2  # repeats the replayed action
    perturb.reset()
    assert perturb(np.array(4), policy_step=True).item() == 4


def test_noise_is_clipped_to_the_bounds():
    bounds = (np.full(3, -1.0, np.float32), np.full(3, 1.0, np.float32))
    perturb = ActionPerturbation(0.0, noise_std=5.0, seed=0, bounds=bounds)
    out = perturb(np.zeros(3, np.float32), policy_step=True)
    assert out.dtype == np.float32 and np.abs(out).max() == 1.0
    assert np.array_equal(perturb(np.zeros(3, np.float32), False), np.zeros(3))


def test_same_seed_same_draws():
    a, b = (ActionPerturbation(0.5, noise_std=0.1, seed=3) for _ in range(2))
    for t in range(20):
        x = np.full(2, t / 20, np.float32)
        assert np.array_equal(a(x, True), b(x, True))


@pytest.mark.parametrize(
    "kwargs, match",
    [({"sticky_prob": 1.5}, "sticky_prob must be in"), ({"noise_std": -1.0}, "noise_std")],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ActionPerturbation(**kwargs)
