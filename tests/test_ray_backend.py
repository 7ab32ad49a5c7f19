"""The Ray backend on a local instance: the same numbers as the local backend, and a task
whose worker dies is retried. Skipped where the optional extra (``pip install -e '.[ray]'``)
is not installed; ``make test`` installs it."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

import abstraction  # noqa: E402
import sim  # noqa: E402
from abstraction import rollout_tasks  # noqa: E402
from experiments.commands.gridworld import run_specs  # noqa: E402
from experiments.gridworld import table2  # noqa: E402
from experiments.gridworld.records import RunSpec  # noqa: E402
from sim.executor import Executor, ensure_ray, shutdown_ray  # noqa: E402

RAY = Executor("ray", cpus=2)


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ensure_ray(cpus=2)
    yield
    shutdown_ray()


def _untimed(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in records]


def test_a_small_sweep_equals_the_local_backend_bit_for_bit():
    specs = [RunSpec(8, 4, 10, seed, 50) for seed in range(3)]
    local: dict = {}
    remote: dict = {}
    run_specs(specs, table2.run, Executor("local", 1), "table2", lambda s, r: local.setdefault(s, r))
    run_specs(specs, table2.run, RAY, "table2", lambda s, r: remote.setdefault(s, r))
    assert set(remote) == set(specs)
    for spec in specs:
        assert _untimed(remote[spec]) == _untimed(local[spec])  # == on floats: bit for bit


def test_a_small_model_estimate_equals_the_local_backend_bit_for_bit(monkeypatch):
    monkeypatch.setattr(rollout_tasks, "CHUNK", 600)  # several tasks per stream
    env = sim.RacetrackEnv("tiny")
    kwargs = dict(samples=3, seed=11, cache_dir=None, holdout_pairs=25, holdout_samples=4)
    mdp_local, local = abstraction.estimate_model(env, jobs=1, **kwargs)
    mdp_ray, remote = abstraction.estimate_model(env, executor=RAY, **kwargs)
    env.close()
    assert (local.counts != remote.counts).nnz == 0
    assert (mdp_local.T != mdp_ray.T).nnz == 0
    np.testing.assert_array_equal(local.holdout_tv, remote.holdout_tv)
    assert local.success == remote.success


def _dies_once(marker: str) -> int:
    """Kills its worker process on the first attempt (the marker file says it was made)."""
    path = Path(marker)
    if not path.exists():
        path.write_text("died once\n")
        os._exit(1)
    return 42


def test_a_task_whose_worker_dies_is_retried(tmp_path):
    marker = tmp_path / "attempted"
    assert RAY.map(_dies_once, [str(marker)]) == [42]
    assert marker.read_text() == "died once\n"


def test_without_retries_a_dead_worker_is_an_error(tmp_path):
    with pytest.raises(ray.exceptions.WorkerCrashedError):
        Executor("ray", cpus=2, retries=0).map(_dies_once, [str(tmp_path / "attempted")])
