"""LearningLoop: what both trainers share (checkpoint writing, learner state, resume)."""

from pathlib import Path

import pytest
import torch
from torch import nn

from torchrl_goexplore.learning import PPOConfig
from torchrl_goexplore.learning.trainer import LearningLoop
from torchrl_goexplore.runs import CheckpointError


class _Config:
    checkpoint_every_s = 1e9
    collect_threads = None
    ppo = PPOConfig()


class _Collector:
    def __init__(self):
        self.stopped = False

    def shutdown(self):
        self.stopped = True


class _Loop(LearningLoop):
    counter_names = ("frames", "seconds")

    def __init__(self, out=None):
        self.config, self.collector, self.env, self.out, self.logger = (
            _Config(), _Collector(), None, out, None,
        )  # fmt: skip
        self.actor, self.critic = nn.Linear(2, 2), nn.Linear(2, 1)
        self.optimizer = torch.optim.Adam([*self.actor.parameters(), *self.critic.parameters()])
        self.frames, self.seconds, self.collect_seconds, self.optim_seconds = 0, 0.0, 0.0, 0.0
        self.history, self._iterator, self._row_order, self._last_checkpoint = [], None, None, 0
        self.written = []

    def iteration(self):
        self.frames += 10
        self.seconds += 1.0
        self.history.append({"frames": self.frames})
        return {"new_frames": 10}

    def write_checkpoint(self, folder: Path) -> Path:
        self.written.append(folder)
        return folder / "checkpoint.pt"

    def summary(self):
        return self.rates()


def test_train_and_close_commits_on_ctrl_c_and_closes(tmp_path):
    loop = _Loop(out=tmp_path)
    closed = []
    loop.close = lambda: closed.append(True)

    def interrupted():
        raise KeyboardInterrupt

    loop.iteration = interrupted
    summary = loop.train_and_close(frames=100)
    assert loop.written == [tmp_path] and closed == [True] and summary["frames"] == 0


def test_train_saves_at_the_end_and_rates_count(tmp_path):
    loop = _Loop(out=tmp_path / "run")
    loop.train(frames=30)
    assert loop.frames == 30 and loop.written == [tmp_path / "run"]
    assert loop.rates()["frames_per_second"] == pytest.approx(10.0)
    # no optimisation ran (every step explored): no rate, rather than frames / 1e-9
    assert loop.rates()["optim_frames_per_second"] is None
    loop.optim_seconds = 2.0
    assert loop.rates()["optim_frames_per_second"] == pytest.approx(15.0)
    with pytest.raises(ValueError, match="no output folder"):
        _Loop().save()


def test_learner_state_round_trip():
    a, b = _Loop(), _Loop()
    a.train(frames=20)
    b.load_learner(a.learner_state())
    assert b.frames == 20 and b.history == a.history
    assert torch.equal(b.actor.weight, a.actor.weight)


def test_a_state_that_does_not_fit_is_refused_and_closes_the_trainer(tmp_path):
    loop = _Loop()
    state = _Loop().learner_state()
    state["actor"] = nn.Linear(3, 2).state_dict()

    with pytest.raises(CheckpointError, match="does not fit this toy"):
        loop.resume_from_state(lambda: loop.load_learner(state), tmp_path / "c.pt", "this toy")
    assert loop.collector.stopped
