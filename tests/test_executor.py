"""The executor seam: task order, driver-side callbacks, option checks, and a model estimate
that does not depend on where its rollouts ran; the finer discretiser."""

from __future__ import annotations

import numpy as np
import pytest

import abstraction
import sim
from abstraction import rollout_tasks
from sim.executor import Executor


def _square(x: int) -> int:
    return x * x


def _fails(x: int) -> int:
    if x == 3:
        raise ArithmeticError("task 3")
    return x


@pytest.mark.parametrize("executor", [Executor(), Executor("local", 2)], ids=["here", "pool"])
def test_map_returns_task_order_and_calls_back_in_the_driver(executor: Executor):
    seen = []
    out = executor.map(_square, range(7), lambda i, r: seen.append((i, r)))
    assert out == [x * x for x in range(7)]
    assert sorted(seen) == [(i, i * i) for i in range(7)]
    assert executor.map(_square, []) == []


def test_a_task_exception_reaches_the_caller():
    with pytest.raises(ArithmeticError, match="task 3"):
        Executor("local", 2).map(_fails, range(5))


@pytest.mark.parametrize("kwargs, match", [
    (dict(backend="spark"), "backend must be one of local, ray"),
    (dict(jobs=0), "jobs must be an integer >= 1"),
    (dict(retries=-1), "retries must be an integer >= 0"),
    (dict(address="auto"), "address is only meaningful with backend='ray'"),
    (dict(backend="ray", cpus=0), "cpus must be an integer >= 1"),
])
def test_bad_options_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Executor(**kwargs)


@pytest.fixture(scope="module")
def tiny_env():
    env = sim.RacetrackEnv("tiny")
    yield env
    env.close()


def _estimate(env, **kwargs):
    return abstraction.estimate_model(env, samples=3, seed=5, cache_dir=None, holdout_pairs=30, holdout_samples=4,
                                      **kwargs)


def test_the_estimate_is_the_same_here_threaded_and_in_a_pool(tiny_env, monkeypatch):
    monkeypatch.setattr(rollout_tasks, "CHUNK", 500)  # several tasks per stream
    mdp1, r1 = _estimate(tiny_env, jobs=1)
    for kwargs in (dict(jobs=2), dict(executor=Executor("local", 2))):
        mdp2, r2 = _estimate(tiny_env, **kwargs)
        assert (r1.counts != r2.counts).nnz == 0
        np.testing.assert_array_equal(r1.holdout_rows, r2.holdout_rows)
        np.testing.assert_array_equal(r1.holdout_tv, r2.holdout_tv)
        assert r1.success == r2.success
        assert (mdp1.T != mdp2.T).nnz == 0


def test_a_prepared_worker_rolls_out_with_its_own_rebuild_as_the_driver_does(tiny_env, monkeypatch):
    import os

    disc = abstraction.Discretizer.for_env(tiny_env)
    spec = rollout_tasks.ModelSpec.of(tiny_env, disc)
    rows = np.repeat(np.arange(40) * 9 + 4, 5)  # pairs s * 9 + 4 (no acceleration), 5 rollouts each
    task = rollout_tasks.RolloutTask(spec, rows, 3, (0, 0), 1)
    monkeypatch.setattr(rollout_tasks, "_BUILT", {})
    rollout_tasks.register(spec, tiny_env.unwrapped.physics, disc)
    driver = rollout_tasks.run_chunk(task)
    monkeypatch.setattr(rollout_tasks, "_BUILT", {})  # as in a fresh worker process
    assert rollout_tasks.prepare(spec) == os.getpid()
    (_, physics, _), = rollout_tasks._BUILT.values()
    assert physics is not tiny_env.unwrapped.physics
    worker = rollout_tasks.run_chunk(task)
    assert rollout_tasks._BUILT[rollout_tasks._spec_key(spec)][1] is physics  # kept, not rebuilt
    np.testing.assert_array_equal(worker.codes, driver.codes)
    np.testing.assert_array_equal(worker.tallies, driver.tallies)


@pytest.mark.parametrize("n, chunk", [(1, 7), (3, 7), (7, 7), (5, 3), (4, 100)])
def test_chunk_tasks_cover_the_repeated_pair_order_exactly(n, chunk):
    rows = np.array([2, 3, 5, 8, 13, 21, 34, 55, 89, 144, 70_000])
    rr = np.repeat(rows, n)
    tasks = [rollout_tasks._chunk_task(None, rows, n, lo, min(chunk, rr.size - lo), 0, (0, i), 1)
             for i, lo in enumerate(range(0, rr.size, chunk))]
    parts = [t.pair_rows() for t in tasks]
    assert [p.size for p in parts] == [min(chunk, rr.size - lo) for lo in range(0, rr.size, chunk)]
    np.testing.assert_array_equal(np.concatenate(parts), rr)
    assert all(p.dtype == np.int64 for p in parts)
    assert all(t.rows.size <= -(-chunk // n) + 1 for t in tasks)  # the distinct pairs only


def test_sets_rolled_out_together_equal_each_set_alone(tiny_env, monkeypatch):
    monkeypatch.setattr(rollout_tasks, "CHUNK", 50)  # partial chunks in both sets, reordered on the way out
    disc = abstraction.Discretizer.for_env(tiny_env)
    a, b = np.arange(0, 90, 3), np.array([5, 17, 40, 41])
    together = rollout_tasks.run_streams(tiny_env, disc, [(a, 4, 0), (b, 7, 1)], 9, Executor("local", 2))
    for (rows, n, stream), got in zip([(a, 4, 0), (b, 7, 1)], together):
        alone = rollout_tasks.run_rollouts(tiny_env, disc, rows, n, 9, stream)
        for x, y in zip(got, alone):
            np.testing.assert_array_equal(x, y)
    assert together[0][1].size == a.size * 4 and together[1][1].size == b.size * 7


def test_the_draws_depend_on_the_seed(tiny_env):
    _, a = _estimate(tiny_env)
    _, b = abstraction.estimate_model(tiny_env, samples=3, seed=6, cache_dir=None, holdout_pairs=0)
    assert (a.counts != b.counts).nnz > 0


def test_progress_reaches_the_total_in_the_driver(tiny_env, monkeypatch):
    monkeypatch.setattr(rollout_tasks, "CHUNK", 700)
    calls = []
    _, report = _estimate(tiny_env, executor=Executor("local", 2), progress=lambda d, t: calls.append((d, t)))
    assert calls[-1] == (report.n_rollouts, report.n_rollouts)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)


def test_resolution_two_splits_each_cell_into_four(tiny_env):
    coarse = abstraction.Discretizer.for_env(tiny_env)
    fine = abstraction.Discretizer.for_env(tiny_env, resolution=2)
    assert fine.n_states == 4 * coarse.n_states
    rng = np.random.default_rng(0)
    s = rng.integers(0, fine.n_states, size=2000)
    x = fine.sample(s, rng)
    np.testing.assert_array_equal(fine.states_of(x), s)  # every sample maps back to its fine state
    # a fine state lies inside the coarse state of its map cell at the same velocity
    np.testing.assert_array_equal(coarse.states_of(x), coarse.states_of(fine.centre(s)))
    np.testing.assert_allclose(fine.centre(s)[:, :2] % 0.5, 0.25)


def test_resolution_the_walls_cannot_reach_is_refused(tiny_env):
    with pytest.raises(ValueError, match="resolution below 4"):
        abstraction.Discretizer.for_env(tiny_env, resolution=4)
    with pytest.raises(ValueError, match="resolution must be an integer >= 1"):
        abstraction.Discretizer.for_env(tiny_env, resolution=0)
    with pytest.raises(ValueError, match="prior_weight > 0 needs resolution 1"):
        abstraction.estimate_model(tiny_env, samples=1, resolution=2, prior_weight=1.0, cache_dir=None)


def test_a_fine_model_is_a_row_stochastic_mdp(tiny_env):
    mdp, report = abstraction.estimate_model(tiny_env, samples=2, seed=0, cache_dir=None, holdout_pairs=0, resolution=2)
    rows = np.asarray(mdp.T.sum(axis=1)).ravel()
    np.testing.assert_allclose(rows, 1.0)
    assert report.domain.states.n_states == mdp.n_states == 4 * abstraction.Discretizer.for_env(tiny_env).n_states



def test_without_the_ray_extra_the_cli_says_how_to_install_it(monkeypatch, capsys, tmp_path):
    import builtins

    from experiments.cli import main

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    code = main(["reproduce", "table2", "--quick", "--seeds", "1", "--backend", "ray", "--output-dir", str(tmp_path)])
    assert code == 2
    assert "pip install -e '.[ray]'" in capsys.readouterr().err
