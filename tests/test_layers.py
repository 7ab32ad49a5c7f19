"""The package arrows of DEVELOPERS.md, read from the source's imports (ast), and no import cycle.

experiments -> sim, abstraction, learning, models; abstraction -> sim, learning;
sim -> models; models -> nothing; learning -> none of them, and never mujoco.
Every import counts, also those inside functions: a deferred import is still a dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("models", "sim", "abstraction", "learning", "experiments")
ALLOWED = {
    "models": set(),
    "sim": {"models"},
    "abstraction": {"sim", "learning"},
    "learning": set(),
    "experiments": {"sim", "abstraction", "learning", "models"},
}
FORBIDDEN_THIRD_PARTY = {"learning": {"mujoco", "gymnasium", "rerun"}}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def source_modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """Ids of the nodes under ``if TYPE_CHECKING:`` (imports for annotations only)."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
            out.update(id(n) for child in node.body for n in ast.walk(child))
    return out


def imports_of(name: str, path: Path, modules: dict[str, Path], runtime_only: bool = False) -> set[str]:
    """The modules ``path`` imports, absolute; ``from pkg import sub`` counts as ``pkg.sub``
    when ``sub`` is a module of ours. ``runtime_only`` leaves out ``if TYPE_CHECKING:`` imports,
    which never run and so cannot close an import cycle (they still count for the arrows)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    tree = ast.parse(path.read_text(), str(path))
    skip = _type_checking_nodes(tree) if runtime_only else set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in modules]
            out.update(subs)
            if len(subs) < len(node.names):
                out.add(target)
    return out


def package_of(module: str) -> str:
    return module.split(".")[0]


def test_source_is_found():
    modules = source_modules()
    assert {package_of(m) for m in modules} == set(PACKAGES)
    assert "experiments.registry" in modules and "learning.mdp" in modules


@pytest.mark.parametrize("package", PACKAGES)
def test_import_arrows(package: str):
    modules = source_modules()
    wrong = []
    for name, path in modules.items():
        if package_of(name) != package:
            continue
        for imported in sorted(imports_of(name, path, modules)):
            top = package_of(imported)
            if top in PACKAGES and top != package and top not in ALLOWED[package]:
                wrong.append(f"{name} imports {imported}")
            if top in FORBIDDEN_THIRD_PARTY.get(package, ()):
                wrong.append(f"{name} imports {imported}")
    assert not wrong, f"{package} may import only {sorted(ALLOWED[package]) or 'none of ours'}:\n" + "\n".join(wrong)


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def module_graph() -> dict[str, set[str]]:
    """Module -> the modules of ours it imports, a package's ``__init__`` left out as a target
    (a submodule importing its own package's re-exports is how a package is used, not a cycle
    between two modules of code)."""
    modules = source_modules()
    inits = {m for m, p in modules.items() if p.name == "__init__.py"}
    graph = {}
    for name, path in modules.items():
        if name in inits:
            continue
        graph[name] = {m for m in imports_of(name, path, modules, runtime_only=True) if m in modules and m not in inits and m != name}
    return graph


def test_type_checking_imports_close_no_cycle(tmp_path):
    a = tmp_path / "a.py"
    a.write_text("from typing import TYPE_CHECKING\nimport os\nif TYPE_CHECKING:\n    from .b import B\n")
    mods = {"p.a": a, "p.b": tmp_path / "b.py"}
    assert imports_of("p.a", a, mods) == {"typing", "os", "p.b"}
    assert imports_of("p.a", a, mods, runtime_only=True) == {"typing", "os"}


def test_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_between_modules():
    found = cycles(module_graph())
    assert not found, "modules that import each other (directly or round a loop):\n" + "\n".join(
        " <-> ".join(c) for c in found)
