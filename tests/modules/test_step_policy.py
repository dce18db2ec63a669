"""StepPolicy: the same entries and values as the TensorDict policy it runs."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn

from torchrl_goexplore.modules.step_policy import StepPolicy
from torchrl_goexplore.robustify import RobustifyTask
from torchrl_goexplore.robustify.tasks import make_networks


def _inputs(task, batch=5):
    if task.task == "fetch":
        td = TensorDict({"observation_vector": torch.randn(batch, 28)}, [batch])
    elif task.task == "downscaled":
        pixels = torch.randint(0, 256, (batch, 12, 105, 80), dtype=torch.uint8)
        td = TensorDict({"pixels": pixels}, [batch])
    else:
        td = TensorDict({"observation": torch.randn(batch, 21)}, [batch])
    td["is_init"] = torch.tensor([[True], [False], [True], [False], [False]])
    _, _, primers = task.make_networks()
    for primer in primers:
        for key, spec in primer.primers.items(True, True):
            td[key] = torch.randn(batch, *spec.shape)
    return td


@pytest.mark.parametrize(
    "task",
    [
        RobustifyTask("fetch", "FetchPickAndPlace-v4"),
        RobustifyTask(
            "downscaled", "ALE/Pong-v5", hidden=32, widths=(8, 8, 8), conv_dtype="bfloat16"
        ),
        RobustifyTask("corridor", "corridor"),
    ],
    ids=["fetch", "atari", "corridor"],
)
def test_same_entries_and_values_as_the_policy(task):
    _, _, policy = make_networks(task)
    assert isinstance(policy, StepPolicy)
    td = _inputs(task)
    for _ in range(3):  # several steps: the recurrent states carry over
        torch.manual_seed(1)
        slow = policy.policy(td.clone())
        torch.manual_seed(1)
        fast = policy(td.clone())
        assert set(slow.keys(True, True)) == set(fast.keys(True, True))
        for key in slow.keys(True, True):
            torch.testing.assert_close(fast[key], slow[key], rtol=0, atol=0, msg=str(key))
        if "next" in slow.keys():
            for key in slow["next"].keys():
                td[key] = slow["next", key]
        td["is_init"] = ~td["is_init"]


def test_other_tensordicts_and_modules():
    _, _, policy = make_networks(RobustifyTask("fetch", "FetchPickAndPlace-v4"))
    td = _inputs(RobustifyTask("fetch", "FetchPickAndPlace-v4")).unsqueeze(0)  # [1, 5]
    torch.manual_seed(0)
    slow = policy.policy(td.clone())
    torch.manual_seed(0)
    assert torch.equal(policy(td.clone())["action"], slow["action"])  # ran by the policy

    class Custom(TensorDictModule):
        pass

    odd = TensorDictSequential(Custom(nn.Linear(2, 2), ["x"], ["y"]))
    assert not StepPolicy.supports(odd)
    with pytest.raises(TypeError, match="cannot run a Custom"):
        StepPolicy(odd)
    plain = TensorDictSequential(TensorDictModule(nn.Linear(2, 2), ["x"], ["y"]))
    assert StepPolicy.supports(plain)
