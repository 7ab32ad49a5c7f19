"""A progress display over a sweep's runs, fed from this process or from worker processes.

On a terminal it is a rich progress bar (the last run's name, done / total, elapsed, remaining);
when the output goes to a file or a pipe (a long sweep under ``nohup``), a plain line at every
5 % of the runs, with the elapsed time and an estimate of what is left, since a bar drawn only
at its end says nothing to someone following the log.

Workers report a run by putting its name on a ``multiprocessing`` queue handed to them when
their process starts (``worker_setup`` as the pool's initializer); the parent drains it while it
waits for their results (:meth:`RunProgress.wait`). A run reported in this process calls
:func:`report` directly.
"""

from __future__ import annotations

import queue as queue_module
import sys
import time
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Any, Callable

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

_sink = None  # where report() sends a finished run's name: a queue's put in a worker, the display here

_LINE_STEP = 0.05  # plain-line mode: a line at every 5 % of the runs


def worker_setup(runs) -> None:
    """A pool initializer: this worker reports its runs to ``runs`` (a multiprocessing queue)."""
    global _sink
    _sink = runs.put


def report(item) -> None:
    """One run finished (``item`` its name), or another message for the driver's ``on_message``
    (a no-op when nobody listens)."""
    if _sink is not None:
        _sink(item)


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class RunProgress:
    """``with RunProgress(total, "styles runs") as bar:`` shows the runs of a sweep as they finish.

    In this process, :func:`report` advances it; :meth:`wait` takes a worker's future and the
    queue its pool reports to. :meth:`print` writes a line above the bar.
    """

    def __init__(self, total: int, description: str, *, console: Console | None = None,
                 on_message: Callable[[Any], None] | None = None, done: int = 0) -> None:
        self.total, self.description, self.done = max(int(total), 1), description, int(done)
        self.on_message = on_message  # what a report that is not a run's name goes to
        self._kept = self.done  # runs done before this display (a resumed sweep): not in its rate
        self.console = console or Console(file=sys.stdout)
        self._bar = None
        self._next_line = (int(self.done / self.total / _LINE_STEP + 1e-9) + 1) * _LINE_STEP
        self._t0 = time.perf_counter()

    def __enter__(self) -> "RunProgress":
        global _sink
        self._previous_sink, _sink = _sink, self._receive
        if self.console.is_terminal:
            self._bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TimeElapsedColumn(), TimeRemainingColumn(), console=self.console, transient=False)
            self._bar.__enter__()
            self._task = self._bar.add_task(self.description, total=self.total, completed=self.done)
        return self

    def __exit__(self, *exc) -> None:
        global _sink
        _sink = self._previous_sink
        if self._bar is not None:
            self._bar.__exit__(*exc)

    def _receive(self, item) -> None:
        if isinstance(item, str):
            self.advance(item)
        elif self.on_message is not None:
            self.on_message(item)

    def advance(self, name: str = "") -> None:
        self.done += 1
        if self._bar is not None:
            self._bar.update(self._task, advance=1, description=f"{self.description}: {name}" if name else
                             self.description)
            return
        share = self.done / self.total
        if share + 1e-12 >= self._next_line or self.done == self.total:
            elapsed = time.perf_counter() - self._t0
            left = elapsed * (self.total - self.done) / max(self.done - self._kept, 1)
            self.console.print(f"{self.description}: {self.done}/{self.total} ({100 * share:.0f} %), "
                               f"{_duration(elapsed)} elapsed, about {_duration(left)} left"
                               + (f" (last: {name})" if name else ""),
                               highlight=False, soft_wrap=True)
            while self._next_line <= share + 1e-12:
                self._next_line += _LINE_STEP

    def print(self, message: str) -> None:
        self.console.print(message, highlight=False, soft_wrap=True)

    def drain(self, runs) -> None:
        """Every run the workers have reported so far."""
        while True:
            try:
                self._receive(runs.get_nowait())
            except queue_module.Empty:
                return

    def settle(self, runs, *, patience: float = 2.0) -> None:
        """After the last result: the reports still in the queue's pipe (a worker's result and its
        reports travel separately), for up to ``patience`` seconds."""
        deadline = time.perf_counter() + patience
        while self.done < self.total and time.perf_counter() < deadline:
            try:
                self._receive(runs.get(timeout=max(deadline - time.perf_counter(), 0.01)))
            except queue_module.Empty:
                return

    def wait(self, future: Future, runs, *, poll: float = 0.25):
        """``future.result()``, advancing the display with the runs the workers report meanwhile."""
        while True:
            try:
                result = future.result(timeout=poll)
            except FutureTimeout:
                self.drain(runs)
                continue
            self.drain(runs)
            return result


class CountProgress:
    """A ``progress(done, total)`` callback (what the racetrack figures call after each finished
    group, counting the groups an earlier run kept) shown as a :class:`RunProgress`, opened at its
    first call: ``with CountProgress("fig7 groups") as progress: run_figure(..., progress=progress)``."""

    def __init__(self, description: str) -> None:
        self.description, self._bar = description, None

    def __enter__(self) -> "CountProgress":
        return self

    def __call__(self, done: int, total: int) -> None:
        if self._bar is None:
            self._bar = RunProgress(total, self.description, done=done - 1).__enter__()
        self._bar.advance()

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)
