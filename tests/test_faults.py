"""Faults and hostile input: corrupt files, unwritable outputs, signals, jobs too large to fit."""

from __future__ import annotations

import io
import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import abstraction
import learning.resources as resources
import sim
from abstraction import cache as model_cache
from experiments.argtypes import preset
from experiments.cli import main
from experiments.mujoco.job import RaceConfig, run_race
from models import TrackError, load_track
from sim.controllers import CenterlineDriver

ROOT = Path(__file__).resolve().parents[1]
SMALL = dict(samples=2, jobs=1, holdout_pairs=5, holdout_samples=5)  # a fast estimate of the tiny track


def _npz(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _big_map(path: Path, n: int = 400) -> Path:
    rows = ["#" * n] + ["#" + "." * (n - 2) + "#" for _ in range(n - 2)] + ["#" * n]
    rows[1] = "#S" + "." * (n - 3) + "#"
    rows[-2] = "#" + "." * (n - 3) + "F#"
    path.write_text("\n".join(rows) + "\n")
    return path


# ---- model cache ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tiny_env():
    env = sim.RacetrackEnv("tiny")
    yield env
    env.close()


def _corruptions(good: bytes, path: Path) -> dict[str, bytes]:
    z = dict(np.load(path))
    flipped = bytearray(good)
    for i in range(len(flipped) // 3, len(flipped) // 3 + 8):
        flipped[i] ^= 0xFF
    nan = dict(z)
    nan["P_data"] = z["P_data"].copy()
    nan["P_data"][0] = np.nan
    unnormalised = dict(z)
    unnormalised["P_data"] = z["P_data"] * 2
    empty_last = dict(z)  # the last row loses its entries: it no longer sums to 1
    cut = int(z["P_indptr"][-2])
    empty_last.update(P_data=z["P_data"][:cut], P_indices=z["P_indices"][:cut],
                      P_indptr=np.minimum(z["P_indptr"], cut))
    return {
        "empty last row": _npz(empty_last),
        "truncated": good[: len(good) // 2],
        "flipped bytes": bytes(flipped),
        "empty": b"",
        "missing key": _npz({k: v for k, v in z.items() if k != "counts_data"}),
        "NaN row": _npz(nan),
        "rows not summing to 1": _npz(unnormalised),
        "a single array": _npz_single(),
    }


def _npz_single() -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.arange(3))
    return buf.getvalue()


def test_corrupt_cache_moved_aside_and_recomputed(tmp_path, tiny_env, caplog):
    mdp, report = abstraction.estimate_model(tiny_env, cache_dir=tmp_path, **SMALL)
    path = report.cache_path
    good = path.read_bytes()
    expected_P = mdp.T.toarray()
    for name, data in _corruptions(good, path).items():
        path.write_bytes(data)
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="apprentice.cache"):
            mdp2, again = abstraction.estimate_model(tiny_env, cache_dir=tmp_path, **SMALL)
        assert not again.cached, name
        aside = path.with_name(path.name + ".corrupt")
        assert aside.is_file(), name
        assert aside.read_bytes() == data, name
        notices = [r.getMessage() for r in caplog.records]
        assert len(notices) == 1 and str(path) in notices[0] and "\n" not in notices[0], name
        np.testing.assert_allclose(mdp2.T.toarray(), expected_P, err_msg=name)  # same seed: same estimate
        aside.unlink()
        _, third = abstraction.estimate_model(tiny_env, cache_dir=tmp_path, **SMALL)
        assert third.cached, name  # the recomputed file is whole again


def test_cache_dir_that_is_a_file_fails_before_the_estimate(tmp_path, tiny_env, monkeypatch):
    target = tmp_path / "not-a-dir"
    target.write_text("x")
    monkeypatch.setattr("abstraction.estimate.run_rollouts", lambda *a, **k: pytest.fail("estimated anyway"))
    monkeypatch.setattr("abstraction.estimate.run_streams", lambda *a, **k: pytest.fail("estimated anyway"))
    with pytest.raises(ValueError, match="not-a-dir is not a directory"):
        abstraction.estimate_model(tiny_env, cache_dir=target, **SMALL)
    with pytest.raises(ValueError, match="--cache-dir"):
        RaceConfig(track="tiny", cache_dir=target, rerun=tmp_path / "r.rrd").validate()


def test_failed_cache_save_keeps_the_estimate(tmp_path, tiny_env, monkeypatch, caplog):
    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(model_cache, "save_npz", full_disk)
    with caplog.at_level(logging.WARNING, logger="apprentice.cache"):
        mdp, report = abstraction.estimate_model(tiny_env, cache_dir=tmp_path, **SMALL)
    assert mdp.n_states == 200 and report.cache_path is None
    assert "No space left on device" in caplog.text


def test_second_process_waits_for_and_reuses_the_estimate(tmp_path, tiny_env):
    # This process plays the first estimator: it holds the claim while the second waits.
    _, made = abstraction.estimate_model(tiny_env, cache_dir=tmp_path / "made", **SMALL)
    target = tmp_path / "shared" / made.cache_path.name  # the key, hence the name, is the same
    target.parent.mkdir()
    code = ("import sim, abstraction, sys; env = sim.RacetrackEnv('tiny'); "
            f"_, r = abstraction.estimate_model(env, cache_dir=sys.argv[1], **{SMALL!r}); print(r.cached)")
    with model_cache.claim(target):
        proc = subprocess.Popen([sys.executable, "-c", code, str(target.parent)], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
        lines = []
        while not lines or (lines[-1] and "another process is estimating" not in lines[-1]):
            lines.append(proc.stderr.readline())  # blocks until the second process reports that it waits
        assert "another process is estimating" in lines[-1], "".join(lines)
        (tmp_path / "copy.tmp").write_bytes(made.cache_path.read_bytes())
        os.replace(tmp_path / "copy.tmp", target)  # the first estimate lands, then the claim ends
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert out.strip() == "True"  # it loaded the first process's estimate instead of redoing it
    assert sorted(p.name for p in target.parent.iterdir() if not p.name.startswith(".")) == [target.name]


def test_claim_reports_a_wait(tmp_path):
    path = tmp_path / "model-x.npz"
    held = threading.Event()
    release = threading.Event()

    def holder():
        with model_cache.claim(path):
            held.set()
            release.wait(10)

    t = threading.Thread(target=holder)
    t.start()
    held.wait(10)
    threading.Timer(0.3, release.set).start()
    with model_cache.claim(path, poll=0.05) as waited:
        assert waited
    t.join()
    with model_cache.claim(path) as waited:
        assert not waited


# ---- demonstrations -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def demos_file(tmp_path_factory, tiny_env):
    path = tmp_path_factory.mktemp("demos") / "demos.npz"
    trajs = sim.drive(tiny_env, CenterlineDriver(tiny_env.track), episodes=2, seed=0)
    sim.save_demonstrations(path, trajs, metadata=tiny_env.world.settings())
    return path


def test_damaged_demonstrations_named(tmp_path, demos_file):
    good = demos_file.read_bytes()
    z = dict(np.load(demos_file))
    shifted = dict(z, state_offsets=z["state_offsets"] + 3)
    beyond = dict(z, step_offsets=np.array([0, 1, 10_000]))
    cases = {
        "truncated": (good[: len(good) // 2], "damaged or truncated"),
        "empty": (b"", "damaged or truncated"),
        "text garbage": (b"this is not an archive\n" * 20, "not a NumPy .npz archive"),
        "a .npy": (_npz_single(), "single .npy array"),
        "missing array": (_npz({k: v for k, v in z.items() if k != "rewards"}), "missing arrays \\['rewards'\\]"),
        "offsets shifted": (_npz(shifted), "state_offsets"),
        "offsets out of range": (_npz(beyond), "step_offsets|has shape"),
        "foreign npz": (_npz({"x": np.arange(3)}), "not an apprentice demonstrations file"),
    }
    for name, (data, message) in cases.items():
        bad = tmp_path / f"{name.replace(' ', '-')}.npz"
        bad.write_bytes(data)
        with pytest.raises(ValueError, match=message) as info:
            sim.load_demonstrations(bad)
        assert str(bad) in str(info.value), name
    with pytest.raises(ValueError, match="no such"):
        sim.load_demonstrations(tmp_path / "missing.npz")
    with pytest.raises(ValueError, match="not a regular file"):
        sim.load_demonstrations(tmp_path)


def test_demonstrations_from_another_map_refused(tmp_path, demos_file, monkeypatch):
    z = dict(np.load(demos_file))
    meta = json.loads(str(z["metadata"]))
    meta["map"] = meta["map"].replace("S...", "S.#.", 1)  # same name, another map
    assert meta["map"] != json.loads(str(z["metadata"]))["map"]
    other = tmp_path / "other-map.npz"
    other.write_bytes(_npz({**z, "metadata": np.array(json.dumps(meta))}))
    monkeypatch.setattr(abstraction, "estimate_model", lambda *a, **k: pytest.fail("estimated before the check"))
    cfg = RaceConfig(track="tiny", demonstrations=other, rerun=tmp_path / "r.rrd", no_cache=True)
    with pytest.raises(ValueError, match="another map"):
        run_race(cfg)
    assert not list(tmp_path.glob(".*tmp"))


# ---- maps -----------------------------------------------------------------------------------------

def test_unreadable_maps_named(tmp_path):
    binary = tmp_path / "binary.txt"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(TrackError, match="binary.txt.*not a text map"):
        load_track(binary)
    folder = tmp_path / "folder.txt"
    folder.mkdir()
    with pytest.raises(TrackError, match="not a regular file"):
        load_track(folder)


# ---- outputs --------------------------------------------------------------------------------------

@pytest.mark.parametrize("rerun, message", [
    (".", "an empty path"),
    ("", "an empty path"),
    ("{tmp}", "is a directory"),
    ("{tmp}/file/under.rrd", "not a directory"),
])
def test_unwritable_rerun_fails_before_any_work(tmp_path, monkeypatch, rerun, message):
    (tmp_path / "file").write_text("x")
    monkeypatch.setattr(sim, "RacetrackEnv", lambda *a, **k: pytest.fail("built the world before the check"))
    cfg = RaceConfig(track="tiny", rerun=Path(rerun.format(tmp=tmp_path)), no_cache=True)
    with pytest.raises(ValueError, match=message) as info:
        run_race(cfg)
    assert "--rerun" in str(info.value)


def test_recorder_close_failure_leaves_no_temporary_file(tmp_path):
    world = sim.build_track("tiny")
    target = tmp_path / "run.rrd"
    rec = sim.Recorder(target, world)
    target.mkdir()  # the rename onto a non-empty directory fails
    (target / "keep").write_text("x")
    with pytest.raises(OSError):
        rec.close()
    assert not list(tmp_path.glob(".*tmp"))
    with pytest.raises(ValueError, match="is a directory"):
        sim.Recorder(tmp_path, world)


def test_cli_turns_os_errors_into_one_line(tmp_path, capsys):
    out = tmp_path / "file" / "map.png"
    (tmp_path / "file").write_text("x")
    assert main(["track", "show", "tiny", "--expert-png", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "Traceback" not in err[0]
    assert main(["track", "show", "tiny", "--expert-png", str(out), "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith("error:")


@pytest.mark.parametrize("fails", ["stream", "track"])
def test_an_interrupt_while_the_recorder_starts_leaves_no_temporary_file(tmp_path, monkeypatch, fails):
    # the caller has no Recorder to abort yet: a SIGTERM there (seen once on a busy machine, in
    # the race below) must not leave the .tmp the recorder had just made
    world = sim.build_track("tiny")
    if fails == "stream":
        def stream(*args, **kwargs):
            raise KeyboardInterrupt
        monkeypatch.setattr(sim.recording.rr, "RecordingStream", stream)
    else:
        def log_track(self, world):
            raise KeyboardInterrupt
        monkeypatch.setattr(sim.Recorder, "log_track", log_track)
    with pytest.raises(KeyboardInterrupt):
        sim.Recorder(tmp_path / "run.rrd", world)
    assert list(tmp_path.iterdir()) == []


def test_sigterm_mid_race_leaves_nothing_half_written(tmp_path):
    rrd = tmp_path / "out" / "race.rrd"
    cmd = [sys.executable, "-m", "experiments", "race", "--track", "tiny", "--jobs", "1", "--samples", "2",
           "--holdout-pairs", "0", "--episodes", "2000", "--no-compare", "--cache-dir", str(tmp_path / "cache"),
           "--rerun", str(rrd)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.monotonic() + 120
    while not list(rrd.parent.glob(".*.tmp")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()[1]  # still racing: the recording's temporary file exists
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    # Python runs the handler between bytecodes, so a long native call delays it; a signal that
    # lands in a finaliser is re-sent (test_sigterm_inside_a_finaliser_still_terminates), the
    # likely cause of two runs that had not exited 60 s after SIGTERM on a busy machine
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err
    left = [p for p in tmp_path.rglob("*") if p.name.endswith(".tmp")]
    assert left == [] and not rrd.exists() and not rrd.with_suffix(".results.json").exists()


# ---- resource guard -------------------------------------------------------------------------------

def test_map_too_large_refused_before_the_world_is_built(tmp_path, monkeypatch):
    big = _big_map(tmp_path / "big.txt")
    monkeypatch.setattr(resources, "available_memory", lambda: 16 * 2**30)
    monkeypatch.setattr(sim, "RacetrackEnv", lambda *a, **k: pytest.fail("built the world"))
    with pytest.raises(resources.ResourceLimitError) as info:
        run_race(RaceConfig(track=str(big), rerun=tmp_path / "r.rrd", no_cache=True))
    text = str(info.value)
    assert "158,404 road cells" in text and "GiB" in text and "--force-size" in text


def test_resource_guard_on_cli(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(resources, "available_memory", lambda: 16 * 2**30)
    monkeypatch.chdir(tmp_path)
    assert main(["race", "--track", "tiny", "--samples", "1000000", "--no-cache"]) == 2
    assert "--force-size" in capsys.readouterr().err
    assert main(["bound", "--domain", "gridworld:100000:100000"]) == 2
    err = capsys.readouterr().err
    assert "10,000,000,000 states" in err and "--force-size" in err


def test_resource_estimates_scale_with_size():
    small, big = resources.gridworld_cost(16, 16), resources.gridworld_cost(512, 16)
    assert big.bytes > small.bytes and big.seconds > small.seconds
    resources.require_fits(small, "--force-size", available=2**34)
    with pytest.raises(resources.ResourceLimitError, match="16x16 = 256 states.*--force-size"):
        resources.require_fits(small, "--force-size", available=2**20)
    with pytest.raises(ValueError, match="size >= 1"):
        resources.gridworld_cost(0, 4)


# ---- env and CLI options --------------------------------------------------------------------------

def test_step_batch_rejects_fractional_actions(tiny_env):
    tiny_env.reset(seed=0)
    states = np.tile(tiny_env.state, (3, 1))
    with pytest.raises(ValueError, match="action 0 is"):
        sim.step_batch(tiny_env, states, np.array([2.9, -0.5, 4.99]))
    with pytest.raises(ValueError, match="0..4"):
        sim.step_batch(tiny_env, states, np.array([0, 5, 1]))
    whole = sim.step_batch(tiny_env, states, np.array([2.0, 0.0, 4.0]), seed=0)
    ints = sim.step_batch(tiny_env, states, np.array([2, 0, 4]), seed=0)
    np.testing.assert_array_equal(whole.next_states, ints.next_states)


def test_nan_continuous_action_leaves_env_unchanged():
    env = sim.RacetrackEnv("tiny", action_mode="continuous")
    env.reset(seed=0)
    env.step(np.array([0.5, 0.0]))
    before, steps = env.state.copy(), env.steps
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    np.testing.assert_array_equal(env.state, before)
    assert env.steps == steps
    env.step(np.array([0.5, 0.0]))  # and it keeps working
    env.close()


def test_reset_rejects_unknown_options(tiny_env):
    with pytest.raises(ValueError, match="unknown reset option.*'stat'"):
        tiny_env.reset(options={"stat": (1.5, 3.5, 0.0, 0.0)})


def test_negative_seed_refused_at_parse_time(capsys):
    with pytest.raises(SystemExit) as info:
        main(["race", "--seed", "-1"])
    assert info.value.code == 2
    assert "--seed: must be >= 0" in capsys.readouterr().err


def test_quick_does_not_override_explicit_flags():
    assert preset(None, True, 1, 10) == 1
    assert preset(None, False, 1, 10) == 10
    assert preset(3, True, 1, 10) == 3


def test_damaged_records_file_named(tmp_path):
    from experiments.gridworld.records import read_records

    path = tmp_path / "table.csv"
    path.write_text("size,seed\n16,0\nsixteen,1\n")
    with pytest.raises(ValueError, match="table.csv, line 3"):
        read_records(path, {"size": int, "seed": int})


def test_solver_failure_is_one_line(monkeypatch, capsys):
    from experiments.commands import gridworld as gridworld_commands
    from learning.errors import SolverError

    def failing(args):
        raise SolverError("LPAL linear program failed: HiGHS status 8 (infeasible)")

    monkeypatch.setattr(gridworld_commands, "print_bound", failing)
    assert main(["bound"]) == 2
    assert capsys.readouterr().err.strip() == "error: LPAL linear program failed: HiGHS status 8 (infeasible)"


@pytest.mark.parametrize("bad", [2.5, "200", True, 0])
def test_env_max_steps_must_be_a_positive_integer(bad):
    with pytest.raises(ValueError, match="max_steps must be an integer >= 1"):
        sim.RacetrackEnv("tiny", max_steps=bad)


def test_cli_prints_warnings_on_one_line(monkeypatch):
    import warnings as w

    import experiments.cli as cli

    monkeypatch.setattr(w, "formatwarning", w.formatwarning)  # restored after the test
    with pytest.raises(SystemExit):
        cli.main(["--version"])
    assert w.formatwarning(UserWarning("a  long\n  message"), UserWarning, "f.py", 3) == "warning: a long message\n"


_SWALLOWED_SIGNAL = """
import argparse, os, signal, sys, time
from experiments import cli

class Finaliser:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)  # arrives while a finaliser runs: Python drops its exception
        time.sleep(0.01)

def job(args):
    Finaliser()
    for _ in range(200):  # 10 s: the run would go on to the end if the signal were lost
        time.sleep(0.05)
    return 0

parser = argparse.ArgumentParser()
parser.set_defaults(func=job)
cli.build_parser = lambda: parser
sys.exit(cli.main([]))
"""


def test_sigterm_inside_a_finaliser_still_terminates(tmp_path):
    proc = subprocess.run([sys.executable, "-c", _SWALLOWED_SIGNAL], cwd=tmp_path, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert proc.returncode == 143, proc.stderr
    assert "terminated" in proc.stderr
