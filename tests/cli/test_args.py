"""Counts and durations on the command line: zero or negative values are refused by name."""

import pytest

from torchrl_goexplore.cli import main


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["explore", "--env", "corridor", "--cells", "corridor", "--frames", "10",
          "--out", "x", "--cells-per-iteration", "0"], "--cells-per-iteration"),
        (["explore", "--env", "corridor", "--cells", "corridor", "--frames", "10",
          "--out", "x", "--steps", "0"], "--steps"),
        (["explore", "--env", "corridor", "--cells", "corridor", "--frames", "10",
          "--out", "x", "--log-every", "0"], "--log-every"),
        (["demos", "--archive", "a", "--out", "b", "--snapshot-every", "0"], "--snapshot-every"),
        (["video", "--fps", "0"], "--fps"),
        (["robustify", "--demos", "d", "--minutes", "-1"], "--minutes"),
        (["policy-explore", "--minutes", "0"], "--minutes"),
    ],
)  # fmt: skip
def test_zero_or_negative_values_are_refused_naming_the_option(argv, option, capsys):
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code == 2
    message = capsys.readouterr().err
    assert f"argument {option}: must be" in message


def test_a_full_disk_outside_a_checkpoint_is_one_line(monkeypatch):
    import errno

    from torchrl_goexplore.cli import commands

    def full(args):
        raise OSError(errno.ENOSPC, "No space left on device", "runs/x/logs/cells.csv")

    monkeypatch.setattr(commands, "run_command", full)
    with pytest.raises(SystemExit, match="no space left on device while writing runs/x/logs"):
        commands.main(["plot", "runs/x"])
