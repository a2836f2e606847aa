"""The import map of graindrag has no cycle and no import from a lower tier to a higher one
(issue 36).  Every ``import`` of every module counts, at module level or inside a
function, and the registry's dynamic imports of the study modules (``MODULES``) too.

The tiers, top down: ``cli``; ``studies.registry``; the study modules (the registry's
``MODULES``); the studies' framework (every other module of ``studies/``); the engine
(every module outside ``studies/``)."""

import ast
from pathlib import Path

from helpers import ROOT

SRC = ROOT / "src"
PKG = SRC / "graindrag"
# upward imports allowed while a move is pending (none now: the steady-state detection
# moved from studies/analysis.py down to graindrag/steady_state.py)
PENDING: set = set()  # (the steady-state move has landed)


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _edges(mods: dict[str, Path]) -> dict[str, set[str]]:
    """{module: the graindrag modules it imports}: ``from a.b import c`` is a.b.c where
    that is a module, else a.b."""
    graph = {}
    for name, path in mods.items():
        is_pkg = path.name == "__init__.py"
        here = name if is_pkg else name.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = here.split(".")[: len(here.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                targets = [
                    f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names
                ]
            else:
                continue
            for t in targets:
                while t and t not in mods:  # import a.b.c where only a.b is ours
                    t = t.rpartition(".")[0]
                if t.startswith("graindrag") and t != name:
                    deps.add(t)
        graph[name] = deps
    reg = "graindrag.studies.registry"
    graph[reg] |= {f"graindrag.studies.{m}" for m in _study_modules(mods)}
    return graph


def _study_modules(mods) -> list[str]:
    tree = ast.parse(mods["graindrag.studies.registry"].read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "MODULES":
            return list(ast.literal_eval(node.value))
    raise AssertionError("studies/registry.py has no MODULES")


def _cycles(graph) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _tier(name: str, studies: set[str]) -> int:
    if name == "graindrag.cli":
        return 4
    if name == "graindrag.studies.registry":
        return 3
    if name in studies:
        return 2
    if name.startswith("graindrag.studies"):
        return 1
    return 0


def test_the_import_graph_has_no_cycle():
    assert _cycles(_edges(_modules())) == []


def test_no_module_imports_from_a_higher_tier():
    mods = _modules()
    graph = _edges(mods)
    studies = {f"graindrag.studies.{m}" for m in _study_modules(mods)}
    upward = sorted(
        (a, b)
        for a, deps in graph.items()
        for b in deps
        if _tier(b, studies) > _tier(a, studies) and (a, b) not in PENDING
    )
    assert upward == []


def test_the_checker_sees_a_cycle_and_a_function_level_import(tmp_path):
    """The walker finds imports inside functions, and a two-module cycle."""
    graph = {"a": {"b"}, "b": {"a"}, "c": {"a"}}
    assert _cycles(graph) == [["a", "b"]]
    mods = _modules()
    edges = _edges(mods)
    # cli imports the sweep only inside its commands
    assert "graindrag.studies.sweep" in edges["graindrag.cli"]
    assert "graindrag.studies.depth" in edges["graindrag.studies.registry"]
