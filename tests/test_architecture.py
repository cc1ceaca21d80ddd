"""The house rules as tests: no import circles, and the dependency direction of DESIGN.md.

Every import statement counts, wherever it is (module level, inside a function, under
`TYPE_CHECKING`): a circle through a lazy import is still two modules that each need the other.
`from pkg import name` depends on `pkg.name` when that is a module, else on `pkg`; the implicit
import of a module's parent package is not an edge (a package `__init__` that exposes its
submodules' API would otherwise always make a circle).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("msq_hsi", "msq", "scenes", "affordance", "hsi")
# who may import whom (DESIGN.md "Dependency direction"; msq_hsi is the ground floor)
ALLOWED = {
    "msq_hsi": set(),
    "msq": {"msq_hsi"},
    "scenes": {"msq_hsi"},
    "affordance": {"msq_hsi", "msq", "scenes"},
    "hsi": {"msq_hsi", "msq", "scenes", "affordance"},
}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("*.py"):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                found.add(sub if sub in known else module)
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)
              and ((isinstance(node.func, ast.Name) and node.func.id == "__import__")
                   or (isinstance(node.func, ast.Attribute)
                       and node.func.attr == "import_module"))):
            found.add(node.args[0].value)
    return {m for m in found if m in known and m != name}


def import_graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    return {m: _imports(m, f, known) for m, f in mods.items()}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_the_detector_finds_a_circle_and_a_lazy_edge(tmp_path):
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert circles(graph) == [["a", "b", "c"]]
    pkg = tmp_path / "p.py"
    pkg.write_text("def f():\n    from x.y import z\n    import x.w\n")
    assert _imports("p", pkg, {"x.y", "x.w", "x"}) == {"x.y", "x.w"}


def test_no_import_circles():
    found = circles(import_graph())
    assert not found, "import circles: " + "; ".join(" <-> ".join(c) for c in found)


@pytest.mark.parametrize("package", PACKAGES)
def test_dependency_direction(package):
    bad = sorted(f"{m} imports {d}" for m, deps in import_graph().items()
                 if m.split(".")[0] == package for d in deps
                 if d.split(".")[0] != package and d.split(".")[0] not in ALLOWED[package])
    assert not bad, f"{package} may import only {sorted(ALLOWED[package])}: {bad}"
