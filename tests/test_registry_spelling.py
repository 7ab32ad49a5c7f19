"""experiments/registry.py is the only module that spells a method: no other module of
experiments/ holds a method's name, results key or label as a string of its own."""

from __future__ import annotations

import ast
from pathlib import Path

from experiments import registry

ROOT = Path(__file__).resolve().parents[1] / "experiments"
# (file, string) pairs that are not a method: the kind of LPAL's expert counts in a benchmark row
NOT_A_METHOD = {("experiments/bench/bench_lpal_solvers.py", "Monte Carlo")}


def spellings() -> set[str]:
    out = set()
    for m in registry.METHODS.values():
        out |= {m.name, m.key, m.label}
    for g in registry.GENERALISERS.values():
        out |= {g.name, g.label}
    for value in vars(registry).values():
        entries = value.values() if isinstance(value, dict) else value if isinstance(value, tuple) else ()
        out |= {s for e in entries if isinstance(e, registry.Entry) for s in (e.key, e.label)}
    return out


def spelled_outside(words: set[str]) -> list[str]:
    found = []
    for path in sorted(ROOT.rglob("*.py")):
        if path.name == "registry.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in words \
                    and (path.relative_to(ROOT.parent).as_posix(), node.value) not in NOT_A_METHOD:
                found.append(f"{path.relative_to(ROOT.parent)}:{node.lineno}: {node.value!r}")
    return found


def test_the_scan_sees_spellings():
    assert {"bootstrapped-mmp", "monte_carlo_mmp", "Manhattan k-NN", "lpal_homomorphism"} <= spellings()
    assert spelled_outside({"race"})  # a word the CLI certainly holds


def test_only_the_registry_spells_a_method():
    found = spelled_outside(spellings())
    assert not found, "spell these through experiments.registry:\n" + "\n".join(found)
