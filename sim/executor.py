"""One seam for running independent tasks: in this process, in a local process pool, or on Ray.

Every sweep of the project (the paper reproductions, the model estimate's rollouts) is a list
of independent tasks, each a picklable top-level function applied to a small argument that
carries seeds, not state. :class:`Executor` runs such a list and returns the results in task
order, whatever order they finish in, so a run gives the same numbers on every backend. The
driver alone writes outputs: ``on_result(index, result)`` is called in the driver as each task
completes (for progress bars and resume caches).

``backend="ray"`` connects to a running cluster (``address``, e.g. ``"auto"`` or
``"ray://head:10001"``) or starts a local instance of ``cpus`` CPUs (default: all) when no
address is given. A task whose worker dies is retried up to ``retries`` times by Ray; an
exception raised by the task itself is not retried and reaches the caller. The workers get
the driver's import path and model cache directory, so that a local instance runs this
checkout; on a cluster every node needs the project installed (see docs/cluster.md).
"""

from __future__ import annotations

import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Callable, Sequence

BACKENDS = ("local", "ray")

OnResult = Callable[[int, Any], None]


class BackendUnavailable(RuntimeError):
    """The requested backend cannot be used here (for Ray: the optional extra is not installed)."""


@dataclass(frozen=True)
class Executor:
    """Where tasks run: ``backend`` "local" (``jobs`` processes; 1 runs in this process) or "ray"."""

    backend: str = "local"
    jobs: int = 1
    address: str | None = None
    retries: int = 3
    cpus: int | None = None

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1:
            raise ValueError(f"jobs must be an integer >= 1, got {self.jobs!r}")
        if isinstance(self.retries, bool) or not isinstance(self.retries, int) or self.retries < 0:
            raise ValueError(f"retries must be an integer >= 0, got {self.retries!r}")
        if self.address is not None and self.backend != "ray":
            raise ValueError("an address is only meaningful with backend='ray'")
        if self.cpus is not None and (isinstance(self.cpus, bool) or not isinstance(self.cpus, int) or self.cpus < 1):
            raise ValueError(f"cpus must be an integer >= 1 or None, got {self.cpus!r}")

    @property
    def parallel(self) -> bool:
        """Whether tasks run outside this process (so each should use one thread)."""
        return self.backend == "ray" or self.jobs > 1

    def describe(self) -> str:
        if self.backend == "ray":
            where = self.address or (f"local instance, {self.cpus} CPUs" if self.cpus else "local instance")
            return f"ray ({where})"
        return f"{self.jobs} local process{'es' if self.jobs > 1 else ''}"

    def map(self, fn: Callable[[Any], Any], tasks: Sequence[Any], on_result: OnResult | None = None) -> list[Any]:
        """``[fn(t) for t in tasks]``, run on this executor; results in task order."""
        tasks = list(tasks)
        if not tasks:
            return []
        if self.backend == "ray":
            return _map_ray(fn, tasks, on_result, self.address, self.retries, self.cpus)
        if self.jobs == 1 or len(tasks) == 1:
            return _map_here(fn, tasks, on_result)
        return _map_pool(fn, tasks, on_result, self.jobs)


def _map_here(fn, tasks, on_result):
    out = []
    for i, task in enumerate(tasks):
        out.append(fn(task))
        if on_result is not None:
            on_result(i, out[-1])
    return out


def _map_pool(fn, tasks, on_result, jobs: int):
    out: list[Any] = [None] * len(tasks)
    with ProcessPoolExecutor(max_workers=min(jobs, len(tasks))) as pool:
        pending = {pool.submit(fn, task): i for i, task in enumerate(tasks)}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    i = pending.pop(future)
                    out[i] = future.result()
                    if on_result is not None:
                        on_result(i, out[i])
        except BaseException:
            stop_pool(pool)
            raise
    return out


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and stop the workers now, so that an interrupted sweep ends
    at once instead of waiting for every running task (a SIGTERM sent to the driver alone
    reaches no worker). They are killed, not sent SIGTERM: a worker turns the exception of its
    task into a result and takes the next task already in the pool's call queue, which
    cancelling does not empty. Workers write no outputs (the driver does), so nothing is left
    half-written. The pool keeps its processes in a private attribute: without it (a Python
    that moved it) the running tasks are waited for, as ``shutdown`` does."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # shutdown forgets them
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.kill()


def import_ray():
    try:
        import ray
    except ImportError as exc:
        raise BackendUnavailable(
            "the ray backend needs Ray: pip install -e '.[ray]' (or pip install 'ray>=2.40')") from exc
    return ray


def worker_env() -> dict[str, str]:
    """Environment variables for Ray workers, taken from the driver: the import path (this
    checkout), the shared model cache, and one BLAS/OpenMP thread per task (the parallelism
    is across tasks)."""
    env = {var: "1" for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    path = os.pathsep.join(p for p in (os.environ.get("PYTHONPATH"), os.getcwd()) if p)
    env["PYTHONPATH"] = path
    if os.environ.get("APPRENTICE_CACHE_DIR"):
        env["APPRENTICE_CACHE_DIR"] = os.path.abspath(os.environ["APPRENTICE_CACHE_DIR"])
    return env


def ensure_ray(address: str | None = None, cpus: int | None = None):
    """Connect to the cluster at ``address``, or start a local instance of ``cpus`` CPUs;
    reuses a live connection."""
    ray = import_ray()
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"runtime_env": {"env_vars": worker_env()},
                                  "log_to_driver": False, "ignore_reinit_error": True}
        if address is None:
            kwargs.update(include_dashboard=False, num_cpus=cpus)
            # Ray starts its workers at nice 15; on a machine shared with other jobs that makes
            # a sweep yield to all of them, where the local pool's workers run at normal priority.
            os.environ.setdefault("RAY_worker_niceness", "0")
        ray.init(address=address, **kwargs)
    return ray


def _apply(fn: Callable[[Any], Any], task: Any) -> Any:
    return fn(task)


_REMOTE_APPLY: list = []  # the one remote function: exported once, whatever ``fn`` each map runs


def _remote_apply(ray):
    if not _REMOTE_APPLY:
        _REMOTE_APPLY.append(ray.remote(_apply))
    return _REMOTE_APPLY[0]


def _map_ray(fn, tasks, on_result, address, retries: int, cpus: int | None):
    ray = ensure_ray(address, cpus)
    remote = _remote_apply(ray).options(max_retries=retries)
    refs = [remote.remote(fn, task) for task in tasks]
    index = {ref: i for i, ref in enumerate(refs)}
    out: list[Any] = [None] * len(tasks)
    pending = list(refs)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                i = index[ref]
                out[i] = ray.get(ref)
                if on_result is not None:
                    on_result(i, out[i])
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    return out


def shutdown_ray() -> None:
    """Disconnect from Ray (and stop a local instance this process started); no-op without Ray."""
    try:
        import ray
    except ImportError:
        return
    if ray.is_initialized():
        ray.shutdown()
