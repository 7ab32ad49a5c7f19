"""The ``apprentice`` command line.

Each module in ``experiments/commands`` adds its sub-commands through a
``register(subparsers)`` function; this file only discovers and dispatches them.
The ``reproduce`` command is shared: modules add their targets with
``register_reproduce(reproduce_subparsers)``.

Errors reach the user as one ``error:`` line and exit status 2 (``--debug`` adds the
traceback); SIGTERM unwinds like Ctrl-C, so no temporary file is left behind.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys
import threading
import traceback
import warnings

from experiments import commands


def version() -> str:
    """The installed package's version (the source tree's pyproject when not installed)."""
    from importlib.metadata import PackageNotFoundError, version as installed

    try:
        return installed("apprentice")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="apprentice",
        description="Apprenticeship learning with few examples: learners, paper reproductions, MuJoCo racetrack.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    reproduce = sub.add_parser("reproduce", help="reproduce a table or figure of the paper")
    reproduce_sub = reproduce.add_subparsers(dest="target", metavar="TARGET", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        if hasattr(module, "register"):
            module.register(sub)
        if hasattr(module, "register_reproduce"):
            module.register_reproduce(reproduce_sub)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so every cleanup path (temporary files) runs."""


def _on_sigterm(signum, frame) -> None:
    raise Terminated()


def run_interruptible(work):
    """``(work(), 0)`` with SIGTERM unwinding like Ctrl-C, for a command (``main``) or a
    ``python -m`` tool's long part; stopped, ``(None, 143)`` after a one-line ``terminated`` (SIGTERM) or ``(None, 130)`` after
    ``interrupted`` (Ctrl-C)."""
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return work(), 0
    except KeyboardInterrupt as e:
        print("terminated" if isinstance(e, Terminated) else "interrupted", file=sys.stderr)
        return None, 143 if isinstance(e, Terminated) else 130
    finally:
        signal.signal(signal.SIGTERM, previous)


def _redeliver_swallowed(hook_args, chained=sys.__unraisablehook__) -> None:
    """sys.unraisablehook: a signal's exception raised inside a finaliser (``__del__``, a
    weakref callback) is printed and dropped by Python, and the run would go on as if never
    signalled, so the signal is sent again shortly, once the finaliser has returned; other
    unraisable exceptions go to ``chained``."""
    exc = hook_args.exc_value
    if isinstance(exc, KeyboardInterrupt):
        signum = signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
        timer = threading.Timer(0.05, os.kill, (os.getpid(), signum))
        timer.daemon = True
        timer.start()
        return
    chained(hook_args)


def _expected_errors() -> tuple[type[BaseException], ...]:
    """Bad input, the file system, memory, the learners' solver failure and a missing
    executor backend (if loaded: the CLI does not import them just to name their errors)."""
    errors: list[type[BaseException]] = [ValueError, OSError, MemoryError]
    learning_errors = sys.modules.get("learning.errors")
    if learning_errors is not None:
        errors.append(learning_errors.SolverError)
    executor = sys.modules.get("sim.executor")  # --backend ray without the ray extra
    if executor is not None:
        errors.append(executor.BackendUnavailable)
    return tuple(errors)


def _message(exc: BaseException) -> str:
    """One line for the user: the error text, or for an OSError the path and the reason."""
    if isinstance(exc, OSError) and exc.strerror:
        where = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f is not None)
        return f"{where}: {exc.strerror}" if where else exc.strerror
    if isinstance(exc, MemoryError):
        return f"out of memory ({exc or 'an allocation failed'}); try a smaller run"
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    """A warning as the user reads it: ``warning: <text>``, without the source line that raised it."""
    return f"warning: {' '.join(str(message).split())}\n"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv  # accepted anywhere on the line, before or after the command
    argv = [a for a in argv if a != "--debug"]
    if not debug:
        warnings.formatwarning = _one_line_warning
    parser = build_parser()
    args = parser.parse_args(argv)
    previous_hook = sys.unraisablehook
    sys.unraisablehook = lambda hook_args: _redeliver_swallowed(hook_args, previous_hook)
    try:
        code, stopped = run_interruptible(lambda: int(args.func(args) or 0))
        return stopped or code
    except BrokenPipeError:  # the reader went away (`| head`): stop quietly
        sys.stdout = open(os.devnull, "w")
        return 141
    except _expected_errors() as exc:  # a clear message, no traceback
        if debug:
            traceback.print_exc()
        print(f"error: {_message(exc)}", file=sys.stderr)
        return 2
    finally:
        sys.unraisablehook = previous_hook


if __name__ == "__main__":
    sys.exit(main())
