"""--help shows every default: each option with a default says it in its help text."""

import argparse

from experiments.cli import build_parser


def _parsers(parser, name="apprentice"):
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


def test_every_default_is_in_the_help():
    missing = []
    for name, parser in _parsers(build_parser()):
        for action in parser._actions:
            if not action.option_strings or action.default in (None, False, [], argparse.SUPPRESS) or action.help is None:
                continue
            if "default" not in action.help.lower():
                missing.append(f"{name} {action.option_strings[-1]} (default {action.default!r})")
    assert not missing, "options whose help hides the default:\n" + "\n".join(missing)
