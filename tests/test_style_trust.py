"""A learned style table that does not drive like its demonstrator is flagged by the race's own
checks, in ``apprentice race --style`` and in ``apprentice reproduce styles`` alike."""

import csv
import json
from types import SimpleNamespace

import numpy as np

from experiments.cli import main
from learning.domains.racetrack import N_ACTIONS


def _episode(steps: int, finished: bool, per_step: float = 5.0):
    rewards = np.full(steps, per_step)
    if finished:
        rewards[-1] = 200.0
    return SimpleNamespace(rewards=rewards, steps=steps, total_reward=float(rewards.sum()), wall_contacts=0,
                           finished=finished)


def test_race_flags_name_a_table_that_never_finishes_and_pass_one_that_drives_like_the_demonstrator():
    from experiments.mujoco.style_race import race_flags

    demonstrator = [_episode(30 + i % 3, True) for i in range(10)]
    demos = [_episode(31, True)]
    stuck = [_episode(200, False, per_step=0.0) for _ in range(10)]
    reasons = race_flags(stuck, demonstrator, demos, gamma=0.99)
    assert any("finishes 0% of its MuJoCo episodes" in r for r in reasons)
    assert any("track reward per step, below the" in r and "demonstration(s)" in r for r in reasons)  # demonstration_check
    assert race_flags([_episode(30 + i % 3, True) for i in range(10)], demonstrator, demos, gamma=0.99) == []


def _stand_still(mdp):
    policy = np.zeros((mdp.n_states, N_ACTIONS))
    policy[:, 0] = 1.0  # "nothing": a car at rest on the start line stays there
    return policy


def test_reproduce_styles_flags_a_table_that_finishes_no_episode(tmp_path, monkeypatch, capsys):
    from experiments.styles import reproduce

    # a learner that reports no doubt of its own: only the race's checks can flag it
    monkeypatch.setattr(reproduce, "_learn", lambda method, mdp, demos, ctx, **kw: (_stand_still(mdp), 0.1, 0.1, []))
    monkeypatch.setenv("APPRENTICE_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "results"
    code = main(["reproduce", "styles", "--track", "tiny", "--settings", "mujoco", "--seeds", "1", "--n", "1",
                 "--episodes", "3", "--samples", "3", "--methods", "mmp", "--styles", "cautious", "--out", str(out)])
    assert code == 0, capsys.readouterr()
    (row,) = list(csv.DictReader(line for line in (out / "styles.csv").read_text().splitlines()
                                 if not line.startswith("#")))
    assert float(row["finish_rate"]) == 0.0
    assert int(row["trust_warnings"]) == int(row["race_warnings"]) >= 1
    assert "finishes 0% of its MuJoCo episodes" in row["trust_reasons"]
    md = (out / "styles.md").read_text()
    assert "flags 1 of 1 runs; 1 finish none of their MuJoCo episodes, 1 of them flagged" in md


def test_style_race_flags_a_table_that_finishes_no_episode(tmp_path, monkeypatch, capsys):
    from experiments.mujoco import style_race
    from experiments.mujoco.job import PolicyRun

    def learn(cfg, chosen, mdp, shown, ctx, stages):
        return [PolicyRun("learned", _stand_still(mdp), {"method": chosen.name, "learn_seconds": 0.1,
                                                          "trust_warnings": []})]

    monkeypatch.setattr(style_race, "_learn", learn)
    rrd = tmp_path / "out" / "race.rrd"
    code = main(["race", "--track", "tiny", "--style", "cautious", "--samples", "3", "--episodes", "3",
                 "--holdout-pairs", "0", "--jobs", "1", "--cache-dir", str(tmp_path / "cache"), "--rerun", str(rrd)])
    out = capsys.readouterr().out
    assert code == 0, out
    res = json.loads(rrd.with_suffix(".results.json").read_text())
    assert res["learned"]["finish_rate"] == 0.0
    assert any("finishes 0% of its MuJoCo episodes" in r for r in res["learned"]["trust_warnings"])
    assert "trust_warnings" not in res["demonstrator"]
    learned_row = next(line for line in out.splitlines() if "learned:" in line)
    assert learned_row.rstrip(" │|").endswith("no")
    assert "WARNING, the learned reward is not to be trusted" in out  # the caption says why
    assert "finishes 0% of its" in " ".join(out.split())


def test_feature_check_flags_episodes_further_from_the_demonstrations_than_the_demonstrator_drives():
    from experiments.mujoco.job import feature_check

    rng = np.random.default_rng(0)
    demonstrations = rng.normal(0.0, 1.0, size=(1, 6))
    demonstrator = rng.normal(0.0, 1.0, size=(20, 6))
    alike = rng.normal(0.0, 1.0, size=(20, 6))  # the demonstrator's own distribution
    assert feature_check(alike, demonstrator, demonstrations) == []
    unlike = alike + np.array([4.0, 0, 0, 0, 0, 0])  # a systematic shift of one feature
    (reason,) = feature_check(unlike, demonstrator, demonstrations)
    assert "drives unlike the demonstrations" in reason and "episode noise" in reason
    # closer to the demonstrations than the demonstrator's own episodes: nothing to warn about
    assert feature_check(np.repeat(demonstrations, 20, axis=0), demonstrator, demonstrations) == []
    assert feature_check(unlike[:1], demonstrator[:1], demonstrations) == []  # no spread to judge noise by


def test_feature_check_names_feature_vectors_of_different_lengths():
    import pytest

    from experiments.mujoco.job import feature_check

    with pytest.raises(ValueError, match="different lengths: 3, 4 and 3"):
        feature_check(np.zeros((2, 3)), np.zeros((2, 4)), np.zeros((1, 3)))


def test_race_flags_judge_the_style_by_features_when_the_track_reward_cannot():
    from experiments.mujoco.style_race import race_flags

    def ep(steps, phi):
        e = _episode(steps, True)
        e.phi = np.asarray(phi, dtype=float)
        return e

    demonstrator = [ep(30 + i % 3, [10.0 + 0.1 * (i % 3), 1.0]) for i in range(10)]
    demos = [ep(31, [10.1, 1.0])]
    # the same track reward per step, finishing every episode, but spending its steps unlike them
    unlike = [ep(30 + i % 3, [2.0 + 0.1 * (i % 3), 9.0]) for i in range(10)]
    features = lambda episodes: np.stack([e.phi for e in episodes])
    assert race_flags(unlike, demonstrator, demos, gamma=0.99) == []  # the track's checks see nothing
    (reason,) = race_flags(unlike, demonstrator, demos, gamma=0.99, features=features)
    assert "drives unlike the demonstrations" in reason
    alike = [ep(30 + i % 3, [10.0 + 0.1 * ((i + 1) % 3), 1.0]) for i in range(10)]
    assert race_flags(alike, demonstrator, demos, gamma=0.99, features=features) == []
    # a demonstration that is not a whole finished episode is not a reference for whole episodes
    cut = [ep(12, [4.0, 0.5])]
    cut[0].finished = False
    assert race_flags(unlike, demonstrator, cut, gamma=0.99, features=features) == []


def test_race_check_names_the_demonstrator_and_the_track_reward_in_a_style_race():
    from experiments.mujoco.job import race_check

    (reason,) = race_check({"finish_rate": 1.0, "reward_per_step": 10.0}, {"finish_rate": 1.0, "reward_per_step": 11.3},
                           reference="demonstrator", reward="track reward")
    assert reason == "it earns 10.00 track reward per step, below 95% of the demonstrator's 11.30"


def test_feature_calibration_writes_a_row_per_style(tmp_path, monkeypatch, capsys):
    from experiments.styles import feature_calibration
    from learning.domains.racetrack_styles import style_names

    monkeypatch.setenv("APPRENTICE_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "calibration.md"
    assert feature_calibration.main(["--track", "tiny", "--samples", "3", "--seeds", "1", "--episodes", "3",
                                     "--output", str(out)]) == 0
    text = out.read_text()
    assert text.startswith("# The race's feature check on policies that drive the style")
    assert "python -m experiments.styles.feature_calibration --track tiny" in text
    for name in style_names():
        assert any(line.startswith(f"| {name} | ") and line.count("/ 1") == 2 for line in text.splitlines())
    (tmp_path / "a-file").write_text("")
    unwritable = tmp_path / "a-file" / "x.md"  # a path under a file: no directory can be made there
    assert feature_calibration.main(["--track", "tiny", "--samples", "3", "--seeds", "1", "--episodes", "3",
                                     "--output", str(unwritable)]) == 2
    assert "error: --output" in capsys.readouterr().err


def test_lpal_choice_refuses_an_unwritable_output_before_any_work(capsys):
    from experiments.styles import lpal_choice

    assert lpal_choice.main(["--seeds", "1", "--output", "/proc/no/such.md"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --output /proc/no/such.md") and "\n" == err[-1] and err.count("\n") == 1


def test_lpal_choice_means_average_each_variant_over_the_seeds():
    from experiments.styles.lpal_choice import means

    rows = [["racer", "0", "bootstrapped LPAL", "1e-08", "0.1", "0.3", "0.5", "0.5"],
            ["racer", "1", "bootstrapped LPAL", "1e-08", "0.3", "0.1", "0.7", "0.7"],
            ["racer", "0", "Monte Carlo LPAL", "1e-08", "0.9", "0.8", "0.9", "0.9"]]
    assert means(rows) == [["racer", "bootstrapped LPAL", "2", "0.200", "0.200", "0.600", "0.600"],
                           ["racer", "Monte Carlo LPAL", "1", "0.900", "0.800", "0.900", "0.900"]]


def test_model_gap_rates_the_style_plan_itself_one_in_the_model(tmp_path, monkeypatch, capsys):
    from experiments.styles import model_gap

    monkeypatch.setenv("APPRENTICE_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "gap.md"
    # the complete expert policy is the style's own plan: 1 of the plan's value and finish visits
    assert model_gap.main(["--track", "tiny", "--samples", "3", "--seeds", "1", "--episodes", "3", "--styles", "racer",
                           "--methods", "complete-policy", "mmp", "--output", str(out)]) == 0
    text = out.read_text()
    assert text.startswith("# Style shortfalls in MuJoCo")
    assert "| racer | 0 | 1 | the complete expert policy | 1.000 | " in text
    row = next(line for line in text.splitlines() if line.startswith("| racer | 0 | 1 | the complete expert policy"))
    assert row.split(" | ")[6] == "1.000"
    assert "| racer | 0 | 1 | Monte Carlo MMP | " in text and "Means over the seeds" in text
    assert model_gap.main(["--styles", "nope"]) == 2 and "unknown style(s) nope" in capsys.readouterr().err
    assert model_gap.main(["--output", "/proc/no/such.md"]) == 2
    assert capsys.readouterr().err.startswith("error: --output /proc/no/such.md")
