"""``apprentice race --style`` and ``apprentice drive --controller style:NAME`` on the tiny track."""

import json

import numpy as np
import rerun.chunk as rrc

import sim
from experiments.cli import main


def _race(tmp_path, *extra):
    rrd = tmp_path / "out" / "race.rrd"
    argv = ["race", "--track", "tiny", "--samples", "3", "--episodes", "3", "--holdout-pairs", "0", "--jobs", "1",
            "--cache-dir", str(tmp_path / "cache"), "--rerun", str(rrd), *extra]
    return main(argv), rrd


def test_style_race_scores_every_policy_and_records_the_demonstrator(tmp_path, capsys):
    code, rrd = _race(tmp_path, "--style", "cautious")
    out = capsys.readouterr().out
    assert code == 0, out
    assert "÷demonstrator" in out and "paper's expert" in out
    res = json.loads(rrd.with_suffix(".results.json").read_text())
    assert res["style"]["name"] == "cautious" and res["style"]["demonstrator"] == "tracker"
    for slot in ("demonstrator", "learned", "monte_carlo_mmp", "paper_expert"):
        for key in ("style_value", "ratio_to_demonstrator", "feature_distance", "model_style_value"):
            assert np.isfinite(res[slot][key]), (slot, key)
    assert res["demonstrator"]["ratio_to_demonstrator"] == 1.0 and res["demonstrator"]["feature_distance"] == 0.0
    runs = {"/".join(str(c.entity_path).split("/")[2:4]) for c in rrc.RrdReader(rrd).stream()
            if str(c.entity_path).startswith("/runs/")}
    assert {"demonstration/0", "demonstrator/0", "demonstrator/2", "learned/0"} <= runs


def test_drive_a_style_saves_continuous_demonstrations_race_reads_them(tmp_path, capsys):
    demos = tmp_path / "racer.npz"
    code = main(["drive", "--track", "tiny", "--controller", "style:racer", "--samples", "3", "--episodes", "2",
                 "--cache-dir", str(tmp_path / "cache"), "--demonstrations", str(demos)])
    assert code == 0, capsys.readouterr().out
    trajs = sim.load_demonstrations(demos)
    assert len(trajs) == 2 and trajs[0].commands.ndim == 2
    assert sim.driving.demonstrations_metadata(demos)["style"] == "racer"
    code, rrd = _race(tmp_path, "--style", "racer", "--demonstrations", str(demos), "--no-compare")
    capsys.readouterr()
    assert code == 0
    res = json.loads(rrd.with_suffix(".results.json").read_text())
    assert res["demonstrations"]["trajectories"] == 2 and "monte_carlo_mmp" not in res


def test_bad_style_and_controller_are_named(tmp_path, capsys):
    assert main(["drive", "--track", "tiny", "--controller", "style:nascar"]) == 2
    assert "unknown style 'nascar'" in capsys.readouterr().err
    code, _ = _race(tmp_path, "--style", "nascar")
    assert code == 2 and "unknown style" in capsys.readouterr().err


def test_drive_a_style_at_the_physics_rate_saves_what_it_drove(tmp_path, capsys):
    servo, period = tmp_path / "servo.npz", tmp_path / "period.npz"
    for path, rate in ((servo, "physics"), (period, "period")):
        code = main(["drive", "--track", "tiny", "--controller", "style:cautious", "--samples", "3", "--episodes", "2",
                     "--cache-dir", str(tmp_path / "cache"), "--command-rate", rate, "--demonstrations", str(path)])
        assert code == 0, capsys.readouterr().out
    meta = sim.driving.demonstrations_metadata(servo)
    assert meta["command_rate"] == "physics" and meta["controller"].startswith("PlanServo")
    a, b = sim.load_demonstrations(servo), sim.load_demonstrations(period)
    assert a[0].commands.ndim == 2 and a[0].frame_states.shape[1] == 4
    n = min(len(a[0].frame_states), len(b[0].frame_states))
    assert not np.allclose(a[0].frame_states[:n], b[0].frame_states[:n])  # the servo drove otherwise
    code, rrd = _race(tmp_path, "--style", "cautious", "--demonstrator", "servo", "--no-compare")
    assert code == 0, capsys.readouterr().out
    assert json.loads(rrd.with_suffix(".results.json").read_text())["style"]["demonstrator"] == "servo"


def test_command_rate_needs_a_style_controller(capsys):
    assert main(["drive", "--track", "tiny", "--command-rate", "physics"]) == 2
    assert "--command-rate physics needs --controller style:NAME" in capsys.readouterr().err
