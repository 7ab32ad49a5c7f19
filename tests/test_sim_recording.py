"""drive(), the demonstrations file and the Rerun recording read back."""

import numpy as np
import pytest
import rerun.chunk as rrc

import sim
from sim.driving import demonstrations_metadata, drive, load_demonstrations, save_demonstrations
from sim.recording import Recorder


class Scripted:
    """A fixed action sequence (cycled), with the optional reset hook."""

    def __init__(self, actions):
        self.actions = actions
        self.resets = []
        self.i = 0

    def reset(self, seed):
        self.resets.append(seed)
        self.i = 0

    def __call__(self, obs):
        a = self.actions[self.i % len(self.actions)]
        self.i += 1
        return a


@pytest.fixture(scope="module")
def env():
    return sim.RacetrackEnv("tiny", max_steps=7)


def test_drive_returns_consistent_trajectories(env):
    ctl = Scripted([1, 0, 0, 4, 4, 1, 1])
    trajs = drive(env, ctl, episodes=2, seed=10, discretizer=lambda obs: int(obs[0]))
    assert ctl.resets == [10, 11]
    for t in trajs:
        assert t.states.shape == (t.steps + 1, 4) and t.cells.shape == (t.steps + 1, 2)
        assert t.commands.tolist() == ctl.actions[: t.steps]
        assert t.discrete_actions.tolist() == t.commands.tolist()
        assert t.discrete_states.tolist() == [int(x) for x in t.states[:, 0].astype(np.float32)]
        assert len(t.frame_time) == t.steps * env.world.substeps
        np.testing.assert_allclose(t.frame_states[env.world.substeps - 1::env.world.substeps], t.states[1:])
        np.testing.assert_allclose(np.diff(t.time), env.world.decision_period)
        assert t.truncated or t.terminated
        assert set(np.unique(t.rewards)) <= {0.0, 5.0, 200.0}


def test_demonstrations_round_trip(env, tmp_path):
    trajs = drive(env, Scripted([1, 0, 3]), episodes=3, seed=0, label="scripted")
    path = save_demonstrations(tmp_path / "demos.npz", trajs, metadata={"track": "tiny"})
    back = load_demonstrations(path)
    assert demonstrations_metadata(path) == {"track": "tiny"}
    assert len(back) == 3
    for a, b in zip(trajs, back):
        for field in ("time", "states", "cells", "commands", "rewards", "wall_contact", "finish", "grip",
                      "frame_time", "frame_states", "discrete_states", "discrete_actions"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
        assert (a.label, a.episode, a.seed, a.terminated, a.truncated) == (b.label, b.episode, b.seed, b.terminated, b.truncated)
    assert not list(tmp_path.glob(".*.tmp"))  # atomic write left no temporary file
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(Exception):
        load_demonstrations(tmp_path / "bad.npz")


def _chunks(path):
    rows = {}
    for chunk in rrc.RrdReader(path).stream():
        rows.setdefault(str(chunk.entity_path), []).append(chunk)
    return rows


def test_recording_reads_back_with_expected_entities(env, tmp_path):
    path = tmp_path / "run.rrd"
    with Recorder(path, env.world) as rec:
        a = drive(env, Scripted([1, 0, 0, 2]), episodes=2, seed=0, recorder=rec, label="expert")
        b = drive(env, Scripted([3, 4, 1]), episodes=1, seed=5, recorder=rec, label="learned")
        assert not path.exists()  # written at close only
    assert path.exists() and not list(tmp_path.glob(".*.tmp"))
    chunks = _chunks(path)
    for entity in ("/track/road", "/track/walls", "/track/start", "/track/finish"):
        assert entity in chunks and all(c.is_static for c in chunks[entity])
    for label, trajs in (("expert", a), ("learned", b)):
        for t in trajs:
            base = f"/runs/{label}/{t.episode}"
            pose = chunks[f"{base}/car"]
            # One pose row per physics step, plus the reset state.
            assert sum(c.num_rows for c in pose) == t.steps * env.world.substeps + 1
            assert all({"step", "sim_time"} <= set(c.timeline_names) for c in pose)
            times = np.concatenate([c.to_record_batch().column("sim_time").to_numpy() for c in pose])
            assert len(np.unique(times)) == len(times)  # each frame at its own simulated time
            schema = pose[0].to_record_batch().schema
            assert "Transform3D:translation" in schema.names
            for name in ("vx", "vy", "speed", "reward", "return"):
                assert f"{base}/scalars/{name}" in chunks, name
            assert sum(c.num_rows for c in chunks[f"{base}/discrete/action"] if not c.is_static) == t.steps
            assert f"{base}/trail" in chunks
    assert sum(c.num_rows for c in chunks["/runs/expert/0/action"]) == a[0].steps
    assert "/runs/expert/0/lookup" not in chunks  # no discretiser: nothing was looked up
    reader = rrc.RrdReader(path)
    assert len(reader.blueprints()) == 1  # the default blueprint travels with the file


def test_aborted_recording_leaves_no_file(env, tmp_path):
    path = tmp_path / "crash.rrd"
    with pytest.raises(RuntimeError):
        with Recorder(path, env.world) as rec:
            drive(env, Scripted([1]), episodes=1, seed=0, recorder=rec)
            raise RuntimeError("boom")
    assert not path.exists() and not list(tmp_path.glob(".*.tmp"))


def _trail_colour(chunks, entity):
    batch = chunks[entity][0].to_record_batch()
    column = next(n for n in batch.schema.names if n.endswith(":colors"))
    return batch.column(column).to_pylist()[0]


def test_every_view_of_the_blueprint_shows_logged_entities(env, tmp_path):
    from sim.recording_layout import matches, view_queries

    path = tmp_path / "race.rrd"
    disc = lambda obs: int(obs[0]) * 7 + int(obs[1])
    with Recorder(path, env.world) as rec:
        drive(env, Scripted([1, 0, 3]), episodes=2, seed=0, recorder=rec, label="expert", discretizer=disc)
        drive(env, Scripted([3, 1]), episodes=1, seed=0, recorder=rec, label="learned", discretizer=disc)
        rec.log_table("| policy | return |\n|---|---|\n| expert | 1 |")
        rec.log_weights("learned", [5.0, 0.0, 200.0])
        cells = env.track.road_cells
        rec.log_cell_values("learned", cells, np.arange(len(cells), dtype=float))
        with pytest.raises(ValueError, match="cells for"):
            rec.log_cell_values("learned", cells, [1.0])
    chunks = _chunks(path)
    entities = set(chunks)
    queries = view_queries(rec.blueprint())
    kinds = {kind for _, kind, _ in queries}
    assert {"Spatial3DView", "TimeSeriesView", "TextLogView", "StateTimelineView", "TextDocumentView",
            "BarChartView"} <= kinds
    for name, kind, exprs in queries:
        for expr in exprs:
            rule = expr.lstrip("+- ")
            # Rerun's entity filters take `**` only as a trailing `/**`
            assert "*" not in rule.removesuffix("/**"), (name, expr)
        shown = {e for e in entities if any(matches(x, e) for x in exprs if x.startswith("+"))}
        assert shown, f"view {name!r} ({kind}) matches no logged entity: {exprs}"
        if kind == "TimeSeriesView":
            assert all(any("Scalars:scalars" in c.to_record_batch().schema.names for c in chunks[e])
                       for e in shown if not e.startswith("/track")), name
    assert "/runs/learned/0/lookup" in entities and "/results/value/learned" in entities
    assert sum(kind == "Spatial3DView" for _, kind, _ in queries) == 2  # the track and the heat map
    assert _trail_colour(chunks, "/runs/expert/0/trail") != _trail_colour(chunks, "/runs/learned/0/trail")


def test_filter_rules():
    from sim.recording_layout import matches

    assert matches("+ /runs/**", "/runs/a/0") and matches("+ /runs/**", "/runs")
    assert not matches("+ /runs/**/scalars/**", "/runs/a/0/scalars/vx")  # not a Rerun filter
    assert matches("+ /runs/a/0/scalars/vx", "/runs/a/0/scalars/vx")
    assert not matches("+ /runs/a/0/scalars", "/runs/a/0/scalars/vx")


def test_a_drive_recording_has_only_views_with_data(env, tmp_path):
    from sim.recording_layout import matches, view_queries

    with Recorder(tmp_path / "drive.rrd", env.world) as rec:
        drive(env, Scripted([1, 0]), episodes=2, seed=0, recorder=rec, label="centerline")  # no discretiser
    entities = set(_chunks(tmp_path / "drive.rrd"))
    for name, kind, exprs in view_queries(rec.blueprint()):
        assert any(matches(x, e) for x in exprs for e in entities), (name, exprs)
    names = [name for name, _, _ in view_queries(rec.blueprint())]
    assert "table look-ups" not in names and not any("compare" in n for n in names)


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600)])
def test_files_take_the_umask_mode(env, tmp_path, umask, mode):
    import os

    from sim.files import atomic_write_text

    old = os.umask(umask)
    try:
        with Recorder(tmp_path / "run.rrd", env.world) as rec:
            drive(env, Scripted([1]), episodes=1, seed=0, recorder=rec)
        atomic_write_text(tmp_path / "out.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "run.rrd").stat().st_mode & 0o777 == mode
    assert (tmp_path / "out.txt").stat().st_mode & 0o777 == mode
