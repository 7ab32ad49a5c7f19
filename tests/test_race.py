"""``apprentice race`` end to end on the tiny track; the method registry; bad input."""

import json

import numpy as np
import pytest
import rerun.chunk as rrc

from experiments.cli import main
from experiments.registry import METHODS, Context, method

KEYS = ("reward_per_step", "steps_to_finish", "wall_contacts_per_step", "finish_rate", "predicted_value",
        "measured_value", "on_policy_predicted_value")


def _race(tmp_path, *extra):
    rrd = tmp_path / "out" / "race.rrd"
    argv = ["race", "--track", "tiny", "--samples", "3", "--episodes", "3", "--holdout-pairs", "10",
            "--cache-dir", str(tmp_path / "cache"), "--rerun", str(rrd), *extra]
    return main(argv), rrd


def _entities(rrd):
    rows = {}
    for chunk in rrc.RrdReader(rrd).stream():
        rows.setdefault(str(chunk.entity_path), []).append(chunk)
    return rows


def test_race_runs_end_to_end_and_its_recording_reads_back(tmp_path, capsys):
    code, rrd = _race(tmp_path, "--demos", "2")
    out = capsys.readouterr().out
    assert code == 0, out
    assert "reward/step" in out and "learned: bootstrapped-mmp" in out and "mmp" in out and "rerun" in out
    results = json.loads(rrd.with_suffix(".results.json").read_text())
    for slot in ("expert", "learned", "monte_carlo_mmp"):
        for key in KEYS:
            assert np.isfinite(results[slot][key]), (slot, key)
    assert results["learned"]["method"] == "bootstrapped-mmp"
    assert results["demonstrations"]["trajectories"] == 2
    assert results["model"]["samples_per_pair"] == 3 and not results["model"]["cached"]
    chunks = _entities(rrd)
    runs = {p.split("/")[2] + "/" + p.split("/")[3] for p in chunks if p.startswith("/runs/")}
    # every raced policy under its own label
    assert runs == {"demonstration/0", "demonstration/1",
                    *(f"{slot}/{i}" for slot in ("expert", "learned", "monte_carlo_mmp") for i in range(3))}
    assert "/results/table" in chunks and "/results/weights/learned" in chunks
    assert "/results/weights/monte_carlo_mmp" in chunks
    assert "/results/value/learned" in chunks  # the learned value heat map
    assert not (rrd.parent / "results.json").exists()
    for run in ("demonstration/0", "learned/2"):
        steps = sum(c.num_rows for c in chunks[f"/runs/{run}/discrete/action"])
        states = sum(c.num_rows for c in chunks[f"/runs/{run}/discrete/state"])
        assert steps >= 1 and states == steps + 1  # the reset state has a discrete state, no action
    # a second run loads the cached model
    code, _ = _race(tmp_path, "--no-compare", "--method", "lpal")
    capsys.readouterr()
    again = json.loads(rrd.with_suffix(".results.json").read_text())
    assert code == 0 and again["model"]["cached"] and "monte_carlo_mmp" not in again
    assert again["learned"]["key"] == "monte_carlo_lpal"


def test_race_takes_recorded_demonstrations(tmp_path, capsys):
    demos = tmp_path / "centerline.npz"
    assert main(["drive", "--track", "tiny", "--episodes", "1", "--demonstrations", str(demos)]) == 0
    code, rrd = _race(tmp_path, "--demonstrations", str(demos), "--no-compare")
    capsys.readouterr()
    assert code == 0
    results = json.loads(rrd.with_suffix(".results.json").read_text())
    assert results["demonstrations"]["source"] == str(demos)
    assert "/runs/demonstration/0/discrete/action" in _entities(rrd)
    # demonstrations of another track are refused before any estimation
    assert main(["race", "--track", "racetrack-2", "--demonstrations", str(demos), "--no-cache"]) == 2
    assert "recorded on 'tiny'" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--method", "nope"], "unknown method"),
    (["--demos", "0"], "--demos"),
    (["--episodes", "0"], "--episodes"),
    (["--demonstrations", "no/such/file.npz"], "no such file"),
    (["--track", "no-such-track"], "unknown track"),
])
def test_race_rejects_bad_input(tmp_path, capsys, argv, message):
    try:
        code, rrd = _race(tmp_path, *argv)
    except SystemExit as exc:  # refused by the argument parser (exit status 2 too)
        code, rrd = exc.code, tmp_path / "out" / "race.rrd"
    assert code == 2 and message in capsys.readouterr().err
    assert not rrd.exists()


def test_method_list(capsys):
    assert main(["race", "--method", "list"]) == 0
    out = capsys.readouterr().out
    assert "bootstrapped-mmp" in out and "lpal+soft-local-homomorphism" in out


def test_every_method_learns_a_policy_on_tiny(tmp_path):
    import abstraction
    import learning
    import sim
    from learning.domains.racetrack import TRUE_WEIGHTS

    env = sim.RacetrackEnv("tiny")
    mdp, report = abstraction.estimate_model(env, samples=2, cache_dir=None, holdout_pairs=0)
    expert = learning.plan(mdp, TRUE_WEIGHTS)
    disc = abstraction.Discretizer.for_env(env)
    demos = abstraction.discretize_demonstrations(
        sim.drive(env, abstraction.TablePolicy(expert, disc), episodes=1, seed=0), disc)
    ctx = Context(expert_policy=expert, coordinates=report.domain.coordinates)
    for name, m in METHODS.items():
        if "homomorphism" in name:
            continue  # the slowest generaliser; covered by its own tests
        policy, weights = m.run(mdp, demos, ctx)
        assert policy.shape == (mdp.n_states, 5) and np.allclose(policy.sum(axis=1), 1.0), name
    assert method("monte_carlo_mmp").name == "mmp" and method("Boot-MMP").name == "bootstrapped-mmp"


def test_reproduce_mujoco_writes_its_figure_on_tiny(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("APPRENTICE_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "results"
    code = main(["reproduce", "mujoco", "--track", "tiny", "--seeds", "1", "--max-trajectories", "2", "--episodes", "2",
                 "--samples", "2", "--jobs", "1", "--methods", "monte_carlo_mmp", "bootstrapped_mmp", "--out", str(out)])
    capsys.readouterr()
    assert code == 0
    body = [line for line in (out / "mujoco.csv").read_text().splitlines() if not line.startswith("#")]
    rows = [line.split(",") for line in body[1:]]
    assert sorted({(r[1], r[4]) for r in rows if r[1] != "expert"}) == [
        ("bootstrapped_mmp", "1"), ("bootstrapped_mmp", "2"), ("monte_carlo_mmp", "1"), ("monte_carlo_mmp", "2")]
    assert (out / "mujoco.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (out / "mujoco.md").read_text()
    assert "What differs from the paper" in text and "bootstrapped MMP" in text
    assert "## Targets (bootstrapped MMP" in text and "No run with w = 0" in text
    # the report rendered again from the CSV alone has the same table and targets
    again = tmp_path / "again"
    again.mkdir()
    assert main(["reproduce", "mujoco", "--from-csv", str(out / "mujoco.csv"), "--out", str(again)]) == 0
    capsys.readouterr()
    rendered = (again / "mujoco.md").read_text()
    assert "Report rendered from its CSV" in rendered
    assert rendered.split("\n", 3)[3] == text.split("\n", 3)[3]  # everything below the provenance line
    assert not (out / "mujoco.partial.csv").exists()  # the checkpoint goes once the run ends
    # a stopped run's checkpoint renders, labelled partial
    lines = (out / "mujoco.csv").read_text().splitlines()
    (again / "mujoco.partial.csv").write_text("\n".join(lines[:2] + ["# Partial run: 1 of the command's 2 (seed, n) "
                                                                     "groups finished"] + lines[2:]) + "\n")
    assert main(["reproduce", "mujoco", "--from-csv", str(again / "mujoco.partial.csv")]) == 0
    capsys.readouterr()
    assert "not the command's full grid" in (again / "mujoco.md").read_text()
    assert main(["reproduce", "mujoco", "--methods", "nope", "--out", str(out)]) == 2
