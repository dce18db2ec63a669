"""Backward curriculum on scripted outcomes."""

import numpy as np
import pytest
import torch

from torchrl_goexplore.robustify import VIRTUAL_DEMO, BackwardCurriculum


def test_start_moves_back_only_when_window_success_reaches_threshold():
    cur = BackwardCurriculum([50], spread=10, threshold=0.25, check_every=1, use_virtual=False)
    assert int(cur.start_points[0]) == 49
    for start in (49, 48, 47):
        cur.report(0, start, success=False, steps=1)
    assert int(cur.start_points[0]) == 49  # 0 of 3
    cur.report(0, 46, success=True, steps=1)  # 1 of 4 = 0.25 over [39, 49]
    assert int(cur.start_points[0]) == 39
    # scripted: always succeed -> the start walks back to 0, one spread per check
    while not cur.done():
        s = int(cur.start_points[0])
        cur.report(0, s, success=True, steps=1)
    assert int(cur.start_points[0]) == 0


def test_never_moves_without_success():
    cur = BackwardCurriculum([30, 40], spread=5, check_every=1, use_virtual=False, seed=1)
    for _ in range(200):
        d, s = cur.sample()
        cur.report(d, s, success=False, steps=3)
    assert cur.start_points.tolist() == [29, 39]


def test_samples_stay_in_spread_or_later():
    cur = BackwardCurriculum([100], spread=20, later_prob=0.2, use_virtual=False, seed=0)
    cur.start_points[0] = 60
    starts = np.array([cur.sample()[1] for _ in range(4000)])
    assert starts.min() >= 40 and starts.max() <= 99
    later = (starts > 60).mean()
    assert 0.15 < later < 0.25  # 20% later (a few draws of the spread land on 60 itself)


def test_virtual_demo_probability_follows_algorithm_2():
    cur = BackwardCurriculum([10, 10, 10], spread=2, check_every=10**9, seed=0)
    # no episodes yet: w_d = 3 / 1, w_v = 1 / 1
    assert cur.virtual_prob() == pytest.approx(1 / 4)
    cur.report(0, 9, success=False, steps=20)
    cur.report(1, 9, success=False, steps=40)  # mean demo episode: 30 steps
    # no virtual episode has ended yet: it counts as long as the demo ones
    assert cur.virtual_prob() == pytest.approx(1 / 4)
    cur.report(VIRTUAL_DEMO, 0, success=False, steps=300)  # mean virtual: 300 steps
    w_d, w_v = 3 / 30, 1 / 300
    assert cur.virtual_prob() == pytest.approx(w_v / (w_d + w_v))
    draws = [cur.sample()[0] for _ in range(20000)]
    assert np.mean(np.array(draws) == VIRTUAL_DEMO) == pytest.approx(w_v / (w_d + w_v), abs=0.01)
    assert BackwardCurriculum([5], use_virtual=False).virtual_prob() == 0.0


def test_checkpoint_round_trip():
    cur = BackwardCurriculum([30], spread=5, check_every=1, seed=3)
    for _ in range(50):
        d, s = cur.sample()
        if d != VIRTUAL_DEMO:
            cur.report(d, s, success=s % 2 == 0, steps=2)
    state = cur.state_dict()
    other = BackwardCurriculum([30], spread=5, check_every=1, seed=99)
    other.load_state_dict(state)
    assert torch.equal(other.start_points, cur.start_points)
    assert [other.sample() for _ in range(20)] == [cur.sample() for _ in range(20)]
    with pytest.raises(ValueError, match="other lengths"):
        BackwardCurriculum([31]).load_state_dict(state)


def test_bad_arguments():
    with pytest.raises(ValueError, match="lengths"):
        BackwardCurriculum([])
    with pytest.raises(ValueError, match="threshold"):
        BackwardCurriculum([5], threshold=0)
    with pytest.raises(ValueError, match="later_prob"):
        BackwardCurriculum([5], later_prob=1.0)
    with pytest.raises(IndexError):
        BackwardCurriculum([5]).report(0, 5, True, 1)


def test_old_failures_fade_so_later_successes_move_the_start():
    def run(half_life):
        cur = BackwardCurriculum(
            [50], spread=10, threshold=0.5, check_every=10, half_life=half_life, use_virtual=False
        )
        for _ in range(100):  # the untrained policy fails at 45 ...
            cur.report(0, 45, success=False, steps=1)
        for _ in range(60):  # ... then learns to succeed there
            cur.report(0, 45, success=True, steps=1)
        return int(cur.start_points[0]), cur

    kept, cur = run(None)
    assert kept == 49  # 60 of 160 < 0.5: the early failures still hold it back
    assert cur.trials[0, 45] == 160
    faded, cur = run(20.0)  # counts halve every 20 steps (two checks)
    assert faded == 39  # [39, 49] holds only the starts at 45: a whole spread back
    assert 0 < cur.trials[0, 45] < 160
    with pytest.raises(ValueError, match="half_life"):
        BackwardCurriculum([5], half_life=0)
