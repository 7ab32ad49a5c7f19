"""``apprentice race`` with continuous demonstrations: the fit block, the model and action options."""

import json

import numpy as np
import pytest

from experiments.cli import main
from experiments.mujoco.demonstration_fit import action_rule


def _race(tmp_path, *extra):
    rrd = tmp_path / "out" / "race.rrd"
    argv = ["race", "--track", "tiny", "--samples", "3", "--episodes", "3", "--holdout-pairs", "10", "--no-compare",
            "--cache-dir", str(tmp_path / "cache"), "--rerun", str(rrd), *extra]
    code = main(argv)
    return code, json.loads(rrd.with_suffix(".results.json").read_text()) if code == 0 else None


@pytest.fixture(scope="module")
def continuous_demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "continuous.npz"
    assert main(["drive", "--track", "tiny", "--controller", "centerline-continuous", "--episodes", "2",
                 "--demonstrations", str(path)]) == 0
    return path


def test_race_reports_how_the_models_explain_continuous_demonstrations(tmp_path, continuous_demos, capsys):
    code, results = _race(tmp_path, "--demonstrations", str(continuous_demos))
    out = capsys.readouterr().out
    assert code == 0 and "demonstration-aware model" in out and "inferred actions" in out
    fit = results["demonstration_fit"]
    assert fit["continuous_commands"] and fit["action_rule"] == "inferred" and fit["model"] == "demonstrations"
    uniform = fit["uniform_model"]
    for block in (uniform["command_actions"], uniform["inferred_actions"], fit["demonstration_model"]["fit"]):
        assert block["steps"] == results["demonstrations"]["pairs"]
        assert 0.0 <= block["zero_share_every_action"] <= block["zero_share"] <= 1.0
        assert np.isfinite(block["visited_holdout_tv"]) and block["visited_holdout_samples"] == 50
    # the inverse model never explains fewer steps than the command mapping; the observed prior explains all
    assert uniform["inferred_actions"]["zero_share"] <= uniform["command_actions"]["zero_share"]
    assert fit["demonstration_model"]["fit"]["zero_share"] == 0.0
    assert fit["demonstration_model"]["states_reestimated"] >= 1 and not fit["demonstration_model"]["cached"]
    code, again = _race(tmp_path, "--demonstrations", str(continuous_demos))
    capsys.readouterr()
    assert again["demonstration_fit"]["demonstration_model"]["cached"]


def test_race_uniform_model_with_command_actions(tmp_path, continuous_demos, capsys):
    code, results = _race(tmp_path, "--demonstrations", str(continuous_demos), "--model", "uniform",
                          "--actions", "command")
    capsys.readouterr()
    assert code == 0
    fit = results["demonstration_fit"]
    assert fit["action_rule"] == "command" and "demonstration_model" not in fit


def test_auto_action_rule_trusts_discrete_commands():
    assert action_rule("auto", continuous_commands=False) == "command"
    assert action_rule("auto", continuous_commands=True) == "inferred"
    with pytest.raises(ValueError, match="--actions"):
        action_rule("best", continuous_commands=True)
