"""No function of the packages is longer than MAX_LINES (tests excluded): long orchestrators
are split into named steps."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("models", "sim", "abstraction", "learning", "experiments")
MAX_LINES = 80
# Being rewritten on another branch; each entry must still be over the limit (else drop it).
PENDING: set[str] = set()


def long_functions(limit: int = MAX_LINES) -> dict[str, int]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    lines = node.end_lineno - node.lineno + 1
                    if lines > limit:
                        out[f"{path.relative_to(ROOT).as_posix()}::{node.name}"] = lines
    return out


def test_long_functions_are_found():
    assert long_functions(limit=5), "the scan finds no function over 5 lines: it reads nothing"


def test_no_function_over_the_limit():
    found = long_functions()
    over = {k: v for k, v in found.items() if k not in PENDING}
    assert not over, f"functions over {MAX_LINES} lines: " + ", ".join(f"{k} ({v})" for k, v in sorted(over.items()))
    assert PENDING <= set(found), f"no longer over the limit, drop from PENDING: {sorted(PENDING - set(found))}"
