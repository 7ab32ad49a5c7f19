"""docs/architecture.md names one function per paper equation: every name must exist."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"


def named_functions() -> list[str]:
    table = DOC.read_text().split("## The paper's equations in the code", 1)[1]
    return sorted(set(re.findall(r"`((?:learning|abstraction|sim|experiments|models)(?:\.\w+)+)", table)))


def resolve(dotted: str):
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(dotted)


def test_the_equation_table_names_functions():
    names = named_functions()
    assert len(names) >= 15
    assert all(callable(resolve(n)) for n in names)
