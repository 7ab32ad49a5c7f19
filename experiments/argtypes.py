"""Argument types for the CLI: a bad number is refused when the line is parsed, naming its flag."""

from __future__ import annotations

import argparse


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def nonnegative_int(text: str) -> int:
    """An integer >= 0 (seeds, counts that may be zero)."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (episodes, samples, steps, workers)."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def preset(explicit: int | None, quick: bool, quick_value: int, full_value: int) -> int:
    """A flag's value: the one given on the line wins; otherwise the ``--quick`` or the full preset."""
    if explicit is not None:
        return explicit
    return quick_value if quick else full_value


# --unvisited-cost: the MMP learners' Eq. 9 margin off the demonstrated states
# (learning.mmp.AUTO_UNVISITED_COSTS; experiments.registry.learner_options maps it)
UNVISITED_COSTS = ("0", "1", "auto")


def add_unvisited_cost_argument(parser, choices: tuple[str, ...] = UNVISITED_COSTS) -> None:
    """``--unvisited-cost`` for the commands that run the MMP learners (default: learning's);
    ``choices`` narrows it (a diagnostic of one fit has no ``auto``)."""
    parser.add_argument("--unvisited-cost", choices=choices, default=None,
                        help="the MMP learners' Eq. 9 margin on states no demonstration visits: 0 (no margin "
                             "there), 1 (every action there counts as a deviation), or auto (fit both, keep the "
                             "one whose policy takes more demonstrated actions); default: 1, refitted with 0 when "
                             "the fit is the zero reward; see docs/race.md")
