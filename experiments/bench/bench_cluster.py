"""The Ray backend: model-estimate throughput on 1 and 2 Ray workers, and Ray's overhead over the
local process pool for ``apprentice reproduce mujoco --quick``.

What is measured:

* Model estimate (``abstraction.estimate_model`` on racetrack-1, no cache, no held-out
  rollouts): rollouts per second on a local Ray instance of 1 CPU and of 2 CPUs (one worker
  per CPU), each after a warm-up estimate that starts the workers and builds their physics,
  beside the same estimate in this process on one thread. The chunks carry their own seeds,
  so the three estimates are the same to the bit (checked).
* ``apprentice reproduce mujoco --quick`` end to end with ``--backend local --jobs 2`` (a
  fork pool) and with ``--backend ray`` on a local instance of 2 CPUs, the instance started
  and its workers warmed beforehand (the start-up is reported apart and not counted). The
  model is estimated into a scratch cache before either run, so both load it.

Wall-clock times; the load average is printed because other jobs sharing the cores slow
every number down (2 cores: a second worker only helps if the other core is free).
"""

from __future__ import annotations

import csv
import os
import tempfile
import time
from pathlib import Path

TITLE = "Ray backend: model-estimate scaling and sweep overhead (issue 18)"
TARGET_SCALING = 1.7  # 2 Ray workers / 1
TARGET_OVERHEAD = 0.20  # Ray over the local pool, reproduce mujoco --quick


def _estimate(env, samples: int, executor=None, jobs: int | None = None):
    import abstraction

    t0 = time.perf_counter()
    _, report = abstraction.estimate_model(env, samples=samples, seed=0, cache_dir=None, holdout_pairs=0,
                                           executor=executor, jobs=jobs, check_size=False)
    return time.perf_counter() - t0, report


def _pause(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def _warm(ray_executor) -> None:
    """Start every worker process of the instance (a task per CPU that waits for the others)."""
    ray_executor.map(_pause, [0.5] * (ray_executor.cpus or 1))


def _scaling(track: str, samples: int) -> tuple[list[str], float]:
    import sim
    from sim.executor import Executor, ensure_ray, shutdown_ray

    env = sim.RacetrackEnv(track)
    rows, rates, reports = [], {}, {}
    seconds, reports["here"] = _estimate(env, samples, jobs=1)
    rates["here"] = reports["here"].n_rollouts / seconds
    rows.append(f"| this process, 1 thread | {reports['here'].n_rollouts:,} | {seconds:.1f} | {rates['here']:,.0f} | |")
    for cpus in (1, 2):
        t0 = time.perf_counter()
        ensure_ray(cpus=cpus)
        ex = Executor("ray", cpus=cpus)
        _warm(ex)
        start = time.perf_counter() - t0
        _estimate(env, 1, executor=ex)  # builds the physics in the workers
        seconds, reports[cpus] = _estimate(env, samples, executor=ex)
        rates[cpus] = reports[cpus].n_rollouts / seconds
        shutdown_ray()
        rel = "" if cpus == 1 else f"{rates[2] / rates[1]:.2f}x"
        rows.append(f"| Ray, {cpus} worker{'s' * (cpus > 1)} (start-up {start:.0f} s, not counted) "
                    f"| {reports[cpus].n_rollouts:,} | {seconds:.1f} | {rates[cpus]:,.0f} | {rel} |")
    env.close()
    same = all((reports["here"].counts != reports[k].counts).nnz == 0 for k in (1, 2))
    if not same:
        raise AssertionError("the Ray estimate differs from the local one")
    return rows, rates[2] / rates[1]


def _mujoco_quick(track: str, out: Path, backend: list[str]) -> float:
    from experiments.cli import main

    t0 = time.perf_counter()
    if main(["reproduce", "mujoco", "--quick", "--track", track, "--out", str(out), *backend]) != 0:
        raise RuntimeError("reproduce mujoco --quick failed")
    return time.perf_counter() - t0


def _untimed_rows(path: Path) -> list[dict]:
    """The CSV's rows without its timing columns (learning seconds differ from run to run)."""
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    return [{k: v for k, v in row.items() if "second" not in k} for row in csv.DictReader(lines)]


def _overhead(track: str) -> tuple[list[str], float]:
    import abstraction
    import sim
    from experiments.mujoco import figure
    from sim.executor import Executor, ensure_ray, shutdown_ray

    env = sim.RacetrackEnv(track, max_steps=figure.MAX_STEPS)
    abstraction.estimate_model(env, samples=20, seed=0)  # into the cache both runs load
    env.close()
    with tempfile.TemporaryDirectory() as scratch:
        local = _mujoco_quick(track, Path(scratch) / "local", ["--backend", "local", "--jobs", "2"])
        figure._STATE.clear()  # the driver's setup is not reused across the two runs
        t0 = time.perf_counter()
        ensure_ray(cpus=2)
        _warm(Executor("ray", cpus=2))
        start = time.perf_counter() - t0
        remote = _mujoco_quick(track, Path(scratch) / "ray", ["--backend", "ray", "--jobs", "2"])
        same = _untimed_rows(Path(scratch) / "local" / "mujoco.csv") == _untimed_rows(Path(scratch) / "ray" / "mujoco.csv")
        shutdown_ray()
    over = remote / local - 1.0
    rows = [f"| local pool, 2 processes | {local:.1f} | | {'same rows' if same else 'rows differ'} |",
            f"| Ray, local instance of 2 CPUs (start-up {start:.0f} s, not counted) | {remote:.1f} | {over:+.0%} | |"]
    return rows, over


def run(quick: bool = False) -> str:
    # racetrack-1 has 28,000 rolled-out pairs: 14 samples make 12 nearly full chunks, an even
    # split between two workers (a 13th chunk would leave one worker idle at the end).
    track, samples = ("tiny", 40) if quick else ("racetrack-1", 14)
    load = os.getloadavg()
    os.environ.setdefault("APPRENTICE_CACHE_DIR", tempfile.mkdtemp(prefix="bench-cluster-"))
    scaling_rows, scaling = _scaling(track, samples)
    overhead_rows, over = _overhead("tiny" if quick else "racetrack-1")
    load_end = os.getloadavg()
    lines = [
        f"Load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1 / 5 / 15 min) at the start, "
        f"{load_end[0]:.1f} at the end, on {os.cpu_count()} cores.", "",
        f"Model estimate, {track}, {samples} rollouts per pair, no held-out rollouts "
        "(the three estimates are identical):", "",
        "| where | rollouts | seconds | rollouts/s | 2 workers / 1 |", "|---|---|---|---|---|", *scaling_rows, "",
        f"Target: 2 Ray workers >= {TARGET_SCALING}x 1 worker: {'met' if scaling >= TARGET_SCALING else 'not met'} "
        f"({scaling:.2f}x).", "",
        f"`apprentice reproduce mujoco --quick` ({'tiny' if quick else 'racetrack-1'}, 1 seed, n = 1..2, 10 episodes, model loaded from the cache):",
        "", "| backend | seconds | Ray over local | results |", "|---|---|---|---|", *overhead_rows, "",
        f"Target: Ray's overhead over the local pool < {TARGET_OVERHEAD:.0%}: "
        f"{'met' if over < TARGET_OVERHEAD else 'not met'} ({over:+.0%}).",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(run())
