"""The sweeps' progress display (plain lines off a terminal, reports from worker processes) and
stopping a pool's workers at once when a sweep is interrupted."""

from __future__ import annotations

import io
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from rich.console import Console

from experiments import run_progress
from sim.executor import stop_pool


def _plain(total: int) -> tuple[run_progress.RunProgress, io.StringIO]:
    out = io.StringIO()
    return run_progress.RunProgress(total, "runs", console=Console(file=out, force_terminal=False, width=200)), out


def test_off_a_terminal_a_line_at_every_5_percent_and_at_the_end():
    bar, out = _plain(40)
    with bar:
        for i in range(40):
            run_progress.report(f"run {i}")  # in this process report() feeds the open display
    lines = out.getvalue().splitlines()
    assert len(lines) == 20
    assert lines[0].startswith("runs: 2/40 (5 %)") and "(last: run 1)" in lines[0]
    assert lines[-1].startswith("runs: 40/40 (100 %)") and "about 0:00 left" in lines[-1]
    run_progress.report("after")  # the display is closed: nobody listens, nothing happens
    assert len(out.getvalue().splitlines()) == 20


def test_few_runs_get_a_line_each():
    bar, out = _plain(3)
    with bar:
        for i in range(3):
            bar.advance(f"r{i}")
    assert [line.split(",")[0] for line in out.getvalue().splitlines()] == [
        "runs: 1/3 (33 %)", "runs: 2/3 (67 %)", "runs: 3/3 (100 %)"]


def _work(k: int) -> int:
    for i in range(k):
        run_progress.report(f"task {k} step {i}")
    return k


def test_workers_reports_reach_the_driver_through_the_queue():
    runs = multiprocessing.get_context().Queue()
    bar, out = _plain(1 + 2 + 3)
    with ProcessPoolExecutor(2, initializer=run_progress.worker_setup, initargs=(runs,)) as pool, bar:
        futures = [pool.submit(_work, k) for k in (1, 2, 3)]
        assert [bar.wait(f, runs) for f in futures] == [1, 2, 3]
        bar.settle(runs)
    assert bar.done == 6
    assert out.getvalue().splitlines()[-1].startswith("runs: 6/6 (100 %)")


def _sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def _stopped(process, timeout: float = 30.0) -> bool:
    """Whether a worker has ended. ``is_alive`` alone cannot say once another waiter has reaped
    the child (after test_ray_backend's local Ray instance in the same process, seen in the full
    suite: ``waitpid`` then fails and ``is_alive`` stays True for a process that is gone)."""
    process.join(timeout=timeout)
    if process.exitcode is not None:
        return True
    try:
        os.kill(process.pid, 0)
    except ProcessLookupError:
        return True
    stat = Path(f"/proc/{process.pid}/stat")
    return stat.exists() and stat.read_text().rsplit(")", 1)[1].split()[0] == "Z"  # a zombie has ended


def test_stop_pool_kills_running_workers_instead_of_waiting_for_them():
    pool = ProcessPoolExecutor(2)
    futures = [pool.submit(_sleep, 600) for _ in range(3)]  # two run, one waits in the call queue
    while not all(f.running() for f in futures[:2]):
        time.sleep(0.05)
    processes = list(pool._processes.values())
    stop_pool(pool)
    assert all(_stopped(p) for p in processes)
    assert futures[2].cancelled() or futures[2].exception(timeout=30) is not None
