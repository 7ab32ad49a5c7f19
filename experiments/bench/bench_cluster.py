"""The Ray backend: model-estimate throughput on 1 and 2 Ray workers, and Ray's overhead over the
local process pool for ``apprentice reproduce mujoco --quick``.

What is measured:

* Model estimate (``abstraction.estimate_model`` on racetrack-1, no cache, no held-out
  rollouts), timed end to end in the driver (rollouts, the driver's merge of the chunks, the
  MDP): rollouts per second in this process on one thread, in the local pool of 2 processes,
  and on a local Ray instance of 1 CPU and of 2 CPUs (one worker per CPU). Every worker is
  prepared first (started, the project imported, the physics built: one task per worker,
  held until all have started), so every configuration is timed in the same steady state: a
  cold worker's first chunk also pays the project's imports (about 0.6 CPU seconds), and a
  warm-up estimate of fewer chunks than workers would leave that cost in one worker of the
  2-worker figure only. Each configuration is timed ``REPEATS`` times in a row; the
  median is reported, with the range. The chunks carry their own seeds, so all the estimates
  are the same to the bit (checked).
* For each configuration, from /proc, the CPU seconds over its timed estimates of the
  rollouts (the workers, or this process), of Ray's own processes (raylet, GCS, agents, log
  monitor), of the driver and of every other process on the machine: what competes with the
  workers for the two cores. With 1 worker the second core is free for Ray's processes and
  the driver; with 2 they compete. Other jobs taking a tenth of a core or more during the
  2-worker estimates are flagged: the ratio then understates the scaling.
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
import statistics
import tempfile
import time
from pathlib import Path

TITLE = "Ray backend: model-estimate scaling and sweep overhead (issue 18)"
TARGET_SCALING = 1.7  # 2 Ray workers / 1
TARGET_OVERHEAD = 0.20  # Ray over the local pool, reproduce mujoco --quick
REPEATS = 3  # timed estimates per configuration (the median is reported)
BUSY = 0.10  # other jobs' share of a core above which the 2-worker figure is flagged


def _estimate(env, samples: int, executor=None, jobs: int | None = None):
    import abstraction

    t0 = time.perf_counter()
    _, report = abstraction.estimate_model(env, samples=samples, seed=0, cache_dir=None, holdout_pairs=0,
                                           executor=executor, jobs=jobs, check_size=False)
    return time.perf_counter() - t0, report


def _pause(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def _prepare_and_hold(job) -> int:
    """Build the physics of ``spec`` in this worker, then hold it (so that the other
    preparation tasks land on the other workers); returns the worker's pid."""
    from abstraction import rollout_tasks

    spec, hold = job
    pid = rollout_tasks.prepare(spec)
    time.sleep(hold)
    return pid


def _warm(ray_executor) -> None:
    """Start every worker process of the instance (a task per CPU that waits for the others)."""
    ray_executor.map(_pause, [0.5] * (ray_executor.cpus or 1))


def _prepare_workers(executor, spec, workers: int) -> float:
    """One preparation task per worker, all held at once; seconds taken. RuntimeError if a
    worker was not reached (two tasks ran in one process)."""
    t0 = time.perf_counter()
    pids = executor.map(_prepare_and_hold, [(spec, 1.0)] * workers)
    if len(set(pids)) != workers:
        raise RuntimeError(f"preparing {workers} workers reached {len(set(pids))} processes")
    return time.perf_counter() - t0


def _descendants(root: int) -> list[int]:
    """The pids of the processes under ``root`` (Linux /proc)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            ppid = int(stat[stat.rindex(")") + 2:].split()[1])
            children.setdefault(ppid, []).append(int(entry))
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        for child in children.get(pid, []):
            out.append(child)
            todo.append(child)
    return out


def _cpu_by_role() -> dict[str, float]:
    """CPU seconds used so far: by this process (the driver), by its reaped children (a local
    pool's workers), by the Ray workers and Ray's other processes under it, and by the whole
    machine (/proc/stat, every process); empty where /proc is not available (not Linux)."""
    if not Path("/proc/stat").exists():
        return {}
    tick = os.sysconf("SC_CLK_TCK")
    own = os.times()
    roles = {"driver": own.user + own.system, "children": own.children_user + own.children_system,
             "workers": 0.0, "ray": 0.0}
    for pid in _descendants(os.getpid()):
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0].decode(errors="replace")
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        seconds = (int(fields[11]) + int(fields[12])) / tick  # utime + stime
        worker = cmd.startswith("ray::") and "Agent" not in cmd  # "ray::IDLE", "ray::_apply"
        roles["workers" if worker else "ray"] += seconds
    # user nice system idle iowait irq softirq steal ...: busy = all but idle, iowait and steal
    ticks = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    roles["machine"] = (sum(ticks[:8]) - ticks[3] - ticks[4] - ticks[7]) / tick
    return roles


def _timed(env, samples: int, executor=None, jobs: int | None = None):
    """``REPEATS`` timed estimates: (rates, last report, CPU seconds by role over them, wall seconds).
    The role "others" is every other process on the machine (other users' jobs)."""
    rates, report, wall = [], None, 0.0
    before = _cpu_by_role()
    for _ in range(REPEATS):
        seconds, report = _estimate(env, samples, executor=executor, jobs=jobs)
        rates.append(report.n_rollouts / seconds)
        wall += seconds
    after = _cpu_by_role()
    cpu = {k: after[k] - before[k] for k in after}
    if cpu:
        cpu["others"] = max(0.0, cpu["machine"] - sum(v for k, v in cpu.items() if k != "machine"))
    return rates, report, cpu, wall


def _cpu_row(label: str, cpu: dict[str, float], wall: float, workers: int) -> str:
    if not cpu:
        return f"| {label} | {wall:.1f} | | | | |"
    busy = cpu["workers"] + cpu["children"] + (cpu["driver"] if workers == 0 else 0.0)
    cores = max(workers, 1)
    ray = f"{cpu['ray']:.2f} ({cpu['ray'] / wall:.1%} of a core)" if workers and cpu["ray"] else ""
    driver = "" if workers == 0 else f"{cpu['driver']:.2f} ({cpu['driver'] / wall:.1%})"
    return (f"| {label} | {wall:.1f} | {busy:.1f} ({busy / (cores * wall):.0%} of {cores} core{'s' * (cores > 1)}) "
            f"| {ray} | {driver} | {cpu['others']:.1f} ({cpu['others'] / wall:.0%} of a core) |")


def _rate_cells(rates: list[float]) -> str:
    return f"{statistics.median(rates):,.0f} | {min(rates):,.0f}-{max(rates):,.0f}"


def _scaling(track: str, samples: int) -> tuple[list[str], list[str], float, float | None]:
    """Table rows, CPU rows, 2 Ray workers / 1, and the share of a core other jobs took during the
    2-worker estimates (None without /proc)."""
    import sim
    from abstraction import rollout_tasks
    from abstraction.discretizer import Discretizer
    from sim.executor import Executor, ensure_ray, shutdown_ray

    env = sim.RacetrackEnv(track)
    spec = rollout_tasks.ModelSpec.of(env, Discretizer.for_env(env.unwrapped))
    rows, rates, reports = [], {}, {}
    _estimate(env, 1, jobs=1)  # this process's stepper built, the code paths warm
    cpu_lines = []
    rates["here"], reports["here"], cpu, wall = _timed(env, samples, jobs=1)
    cpu_lines.append(_cpu_row("this process, 1 thread", cpu, wall, 0))
    n = reports["here"].n_rollouts
    rows.append(f"| this process, 1 thread | {n:,} | {_rate_cells(rates['here'])} | |")
    pool = Executor("local", jobs=2)
    rates["pool"], reports["pool"], cpu, wall = _timed(env, samples, executor=pool)
    cpu_lines.append(_cpu_row("local pool, 2 processes", cpu, wall, 2))
    rel = statistics.median(rates["pool"]) / statistics.median(rates["here"])
    rows.append(f"| local pool, 2 processes (forked per estimate) | {n:,} | {_rate_cells(rates['pool'])} "
                f"| {rel:.2f}x of this process |")
    for cpus in (1, 2):
        t0 = time.perf_counter()
        ensure_ray(cpus=cpus)
        ex = Executor("ray", cpus=cpus)
        _warm(ex)
        start = time.perf_counter() - t0
        prepare = _prepare_workers(ex, spec, cpus)
        rates[cpus], reports[cpus], cpu, wall = _timed(env, samples, executor=ex)
        shutdown_ray()
        rel = "" if cpus == 1 else f"{statistics.median(rates[2]) / statistics.median(rates[1]):.2f}x"
        rows.append(f"| Ray, {cpus} worker{'s' * (cpus > 1)} (start-up {start:.0f} s and worker preparation "
                    f"{prepare:.1f} s, not counted) | {n:,} | {_rate_cells(rates[cpus])} | {rel} |")
        cpu_lines.append(_cpu_row(f"Ray, {cpus} worker{'s' * (cpus > 1)}", cpu, wall, cpus))
        others = cpu["others"] / wall if cpu else None
    env.close()
    same = all((reports["here"].counts != reports[k].counts).nnz == 0 for k in ("pool", 1, 2))
    if not same:
        raise AssertionError("an estimate on another backend differs from the one in this process")
    return rows, cpu_lines, statistics.median(rates[2]) / statistics.median(rates[1]), others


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
    scaling_rows, cpu_rows, scaling, others = _scaling(track, samples)
    overhead_rows, over = _overhead("tiny" if quick else "racetrack-1")
    load_end = os.getloadavg()
    lines = [
        f"Load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1 / 5 / 15 min) at the start, "
        f"{load_end[0]:.1f} at the end, on {os.cpu_count()} cores.", "",
        f"Model estimate, {track}, {samples} rollouts per pair, no held-out rollouts (all the estimates are "
        f"identical); rollouts/s timed end to end in the driver, median and range of {REPEATS} estimates in a row, "
        "each configuration prepared first (workers started, imports done, physics built):", "",
        "| where | rollouts | rollouts/s | range | 2 workers / 1 |", "|---|---|---|---|---|", *scaling_rows, "",
        f"Target: 2 Ray workers >= {TARGET_SCALING}x 1 worker: {'met' if scaling >= TARGET_SCALING else 'not met'} "
        f"({scaling:.2f}x). With 1 worker the instance has 1 CPU and the second core is left to Ray's own "
        "processes and the driver; with 2 workers they share the two cores with the workers. CPU seconds over the "
        f"{REPEATS} timed estimates of each configuration, from /proc (the rollouts: the workers', or this process's "
        "when they run here; 'other jobs': every other process on the machine, which takes cores from the "
        "rollouts):", "",
        "| where | wall seconds | rollouts' CPU seconds | Ray's own processes | driver | other jobs |",
        "|---|---|---|---|---|---|",
        *cpu_rows, "",
        *([f"The machine was not free: other jobs took {others:.0%} of a core during the 2-worker estimates, "
           "so 2 workers had less than 2 cores and the ratio understates the scaling.", ""]
          if others is not None and others > BUSY else []),
        f"`apprentice reproduce mujoco --quick` ({'tiny' if quick else 'racetrack-1'}, 1 seed, n = 1..2, 10 episodes, model loaded from the cache):",
        "", "| backend | seconds | Ray over local | results |", "|---|---|---|---|", *overhead_rows, "",
        f"Target: Ray's overhead over the local pool < {TARGET_OVERHEAD:.0%}: "
        f"{'met' if over < TARGET_OVERHEAD else 'not met'} ({over:+.0%}).",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(run())
