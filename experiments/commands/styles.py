"""``apprentice reproduce styles``: driving styles learned from n demonstrations (see experiments/styles)."""

from __future__ import annotations


def register_reproduce(reproduce_subparsers) -> None:
    from experiments.styles.reproduce import register

    register(reproduce_subparsers)
