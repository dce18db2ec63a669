"""Settings presets of ``goexplore robustify``."""

import json

import pytest

from torchrl_goexplore.cli import main
from torchrl_goexplore.robustify.presets import BASE, preset_settings, resolve_settings

KEY_DEMO = {"demos": [{"length": 195, "score": 100.0}]}


def test_command_line_wins_then_preset_then_base():
    settings = resolve_settings({"num_envs": 4, "lr": None}, "measured", "fetch", {})
    assert settings["num_envs"] == 4  # given
    assert settings["lr"] == 5e-4 and settings["obs_norm"] is True  # the Fetch preset
    assert settings["rollout_len"] == BASE["rollout_len"]  # neither: the command's default
    assert set(settings) == set(BASE)


def test_preset_minibatches_never_exceed_the_envs_given():
    assert resolve_settings({"num_envs": 2}, "measured", "fetch", {})["minibatches"] == 2
    given = {"num_envs": 2, "minibatches": 4}  # given both: left to the config's check
    assert resolve_settings(given, "measured", "fetch", {})["minibatches"] == 4


def test_measured_atari_evaluation_follows_the_demonstrations():
    settings = preset_settings("measured", "montezuma", KEY_DEMO)
    # the first-key run: stop at 100 points, cut at 400 steps for a 195-step demonstration
    assert settings["eval_stop_score"] == 100.0 and settings["eval_max_steps"] == 400
    assert settings["grey"] is True and settings["hidden"] == 256
    longer = {"demos": [{"length": 195, "score": 100.0}, {"length": 260, "score": 400.0}]}
    settings = preset_settings("measured", "montezuma", longer)
    assert settings["eval_stop_score"] == 400.0 and settings["eval_max_steps"] == 600


def test_paper_preset_is_the_published_hyperparameters():
    settings = resolve_settings({}, "paper", "montezuma", KEY_DEMO)
    assert (settings["num_envs"], settings["sil_envs"]) == (32, 2)
    assert (settings["rollout_len"], settings["epochs"], settings["minibatches"]) == (128, 4, 1)
    assert settings["lr"] == 1e-4 and settings["hidden"] == 800 and settings["grey"] is False
    assert settings["eval_max_steps"] is None  # evaluation as the command's defaults


@pytest.mark.parametrize(
    ("preset", "task", "match"),
    [("fast", "montezuma", "must be one of"), ("paper", "pong", "unknown task 'pong'")],
)
def test_unknown_preset_or_task_is_refused(preset, task, match):
    with pytest.raises(ValueError, match=match):
        preset_settings(preset, task, {})


def test_cli_prints_and_stores_the_settings(demos_dir, tmp_path, capsys):
    out = tmp_path / "rob"
    argv = ["robustify", "--demos", str(demos_dir), "--out", str(out), "--frames", "32"]
    assert main(argv + ["--preset", "paper", "--num-envs", "2", "--rollout-len", "16"]) == 0
    printed = capsys.readouterr().out
    assert "robustify settings (paper preset for corridor)" in printed
    summary = json.loads((out / "summary.json").read_text())
    preset = summary["config"]["extra"]["preset"]
    assert preset["name"] == "paper" and preset["task"] == "corridor"
    assert preset["settings"]["num_envs"] == 2 and preset["settings"]["sil_envs"] == 2
    assert summary["config"]["num_sil_envs"] == 2 and summary["config"]["threshold"] == 0.1


@pytest.mark.parametrize(("native", "expected"), [(True, "bfloat16"), (False, "float32")])
def test_measured_atari_asks_for_bfloat16_only_where_it_runs_natively(
    monkeypatch, native, expected
):
    devices = []

    def fake_fast_bfloat16(device):
        devices.append(device)
        return native

    monkeypatch.setattr("torchrl_goexplore.robustify.presets.fast_bfloat16", fake_fast_bfloat16)
    settings = resolve_settings({"device": "cuda:0"}, "measured", "montezuma", KEY_DEMO)
    assert settings["conv_dtype"] == expected and devices == ["cuda:0"]
    given = {"conv_dtype": "bfloat16"}  # the command line still wins
    assert resolve_settings(given, "measured", "montezuma", KEY_DEMO)["conv_dtype"] == "bfloat16"
    assert devices[-1] == "cpu"


def test_cli_switches_reach_the_config_and_a_bad_init_scale_is_refused(demos_dir, tmp_path):
    out = tmp_path / "rob"
    argv = ["robustify", "--demos", str(demos_dir), "--frames", "32", "--num-envs", "2"]
    assert main(argv + ["--rollout-len", "16", "--bootstrap-truncated", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["ppo"]["bootstrap_truncated"] is True
    assert summary["config"]["extra"]["preset"]["settings"]["bootstrap_truncated"] is True
    with pytest.raises(SystemExit, match="init_scale applies to fetch tasks only"):
        main(argv + ["--init-scale", "0.3", "--out", str(tmp_path / "bad")])


def test_measured_fetch_bootstraps_and_starts_narrow_unless_told_otherwise():
    settings = resolve_settings({}, "measured", "fetch", {})
    assert settings["bootstrap_truncated"] is True and settings["init_scale"] == 0.3
    given = {"bootstrap_truncated": False, "init_scale": 1.0}  # --no-bootstrap-truncated
    settings = resolve_settings(given, "measured", "fetch", {})
    assert settings["bootstrap_truncated"] is False and settings["init_scale"] == 1.0
    paper = resolve_settings({}, "paper", "fetch", {})
    assert paper["bootstrap_truncated"] is False and paper["init_scale"] == 1.0
