"""close_batched_env: closing a TorchRL batched env keeps torch's thread count."""

import pytest
import torch
import torchrl
from torchrl.envs import GymEnv, SerialEnv, TransformedEnv

from torchrl_goexplore.envs.threads import close_batched_env, keep_torch_threads


@pytest.fixture
def one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _env():
    env = TransformedEnv(SerialEnv(2, lambda: GymEnv("CartPole-v1")))
    env.reset()
    return env


def test_torchrl_raises_the_thread_count_when_a_serial_env_closes(one_thread):
    if torchrl._THREAD_POOL_INIT < 2:
        pytest.skip("torch had one thread when TorchRL was imported: nothing to give back")
    env = _env()
    env.close()
    assert torch.get_num_threads() == 2  # the behaviour close_batched_env guards against


def test_close_batched_env_keeps_the_thread_count(one_thread):
    env = _env()
    close_batched_env(env)
    assert env.is_closed and torch.get_num_threads() == 1
    close_batched_env(env)  # closing twice is allowed
    with pytest.raises(RuntimeError):
        close_batched_env(env, raise_if_closed=True)


def test_keep_torch_threads_restores_after_an_error(one_thread):
    with pytest.raises(ValueError), keep_torch_threads():
        torch.set_num_threads(2)
        raise ValueError
    assert torch.get_num_threads() == 1
