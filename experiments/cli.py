"""The ``apprentice`` command line.

Each module in ``experiments/commands`` adds its sub-commands through a
``register(subparsers)`` function; this file only discovers and dispatches them.
The ``reproduce`` command is shared: modules add their targets with
``register_reproduce(reproduce_subparsers)``.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except ValueError as exc:  # bad input: a clear message, no traceback
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
