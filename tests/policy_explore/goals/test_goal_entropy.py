"""UPDATEENTROPY: e = 1 + (0.01 max(0, t - D))^2."""

from __future__ import annotations

import numpy as np
import pytest

from torchrl_goexplore.policy_explore.goals import EXPLORE_EXPECTED_STEPS, entropy_temperature


def test_values_by_hand():
    assert entropy_temperature(0, 0) == 1.0
    assert entropy_temperature(40, 50) == 1.0  # ahead of the pace: no change
    assert entropy_temperature(50, 50) == 1.0
    assert entropy_temperature(150, 50) == pytest.approx(2.0)
    assert entropy_temperature(350, 50) == pytest.approx(10.0)
    assert entropy_temperature(17, 7) == pytest.approx(1.01)


def test_exploring_pace_is_fifty_steps():
    assert EXPLORE_EXPECTED_STEPS == 50
    assert entropy_temperature(250, EXPLORE_EXPECTED_STEPS) == pytest.approx(5.0)


def test_arrays_broadcast():
    e = entropy_temperature(np.array([0, 110, 210]), np.array([10, 10, 10]))
    np.testing.assert_allclose(e, [1.0, 2.0, 5.0])
    assert isinstance(e, np.ndarray)
    assert isinstance(entropy_temperature(3, 1), float)


def test_scale_and_power():
    assert entropy_temperature(20, 0, scale=0.1, power=1.0) == pytest.approx(3.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"steps": -1, "expected": 0}, "steps"),
        ({"steps": 1, "expected": -1}, "expected"),
        ({"steps": 1, "expected": 0, "scale": -0.1}, "scale"),
        ({"steps": 1, "expected": 0, "power": 0.0}, "power"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        entropy_temperature(**kwargs)
