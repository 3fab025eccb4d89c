"""The package's structure: its import graph has no cycle and data flows one way (problem -> transcription ->
backend -> verification -> solution -> export), read from every import statement of every module (function-level
ones included; only ``if TYPE_CHECKING:`` blocks are left out)."""

from __future__ import annotations

import ast
from pathlib import Path

import jaxocp

import pytest

PACKAGE = Path(jaxocp.__file__).resolve().parent


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.dump(node.test):
            skipped.update(id(n) for n in ast.walk(node))
    out = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            out.update(_resolve(a.name) for a in node.names if a.name.startswith("jaxocp"))
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("jaxocp"):
            for a in node.names:
                full = f"{node.module}.{a.name}"
                out.add(full if full in MODULES else _resolve(node.module))
    return out - {None}


GRAPH = {name: _imports(path) - {name} for name, path in MODULES.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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
                found.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_the_import_graph_has_no_cycle():
    assert len(MODULES) > 30 and GRAPH["jaxocp.pipeline"]  # the graph was read
    assert _cycles(GRAPH) == []


def test_cycle_detection_sees_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


BACKENDS = ["jaxocp.solvers.ipopt", "jaxocp.solvers.ipm", "jaxocp.solvers.ipm_batch", "jaxocp.solvers.al",
            "jaxocp.solvers.continuous", "jaxocp.solvers.batching", "jaxocp.solvers.result"]  # fmt: skip
TRANSCRIPTION_LOW = ["jaxocp.transcription.layout", "jaxocp.transcription.sparsity", "jaxocp.transcription.paths"]
RULES = [
    # (modules, what they must not import): the layers below never reach up
    (["jaxocp._cache." + m for m in ("folders", "keys", "stats", "loaded", "traces", "executables", "solves",
                                     "arrays")],
     [m for m in MODULES if not m.startswith("jaxocp._cache") and m != "jaxocp.errors"]),
    (BACKENDS, ["jaxocp.verify", "jaxocp.solution", "jaxocp.simulate", "jaxocp.pipeline", "jaxocp.solvers.phases"]),
    (["jaxocp.verify", "jaxocp.simulate", "jaxocp.trajectory", "jaxocp.problem"]
     + [m for m in MODULES if m.startswith("jaxocp.transcription")],
     ["jaxocp.solution", "jaxocp.pipeline", "jaxocp.io", "jaxocp.plotting"] + BACKENDS[:-1]),
    (["jaxocp.io", "jaxocp.plotting"], ["jaxocp.solution", "jaxocp.pipeline"]),
    ([m for m in MODULES if m not in ("jaxocp", "jaxocp.cli")], ["jaxocp", "jaxocp.cli"]),
    (TRANSCRIPTION_LOW, ["jaxocp.transcription.nlp", "jaxocp.transcription.dense", "jaxocp.transcription"]),
]  # fmt: skip


@pytest.mark.parametrize("lower, upper", RULES, ids=["cache", "backends", "checks", "export", "top", "layout"])
def test_no_arrow_runs_back_up(lower, upper):
    ups = {(m, u) for m in lower for u in GRAPH[m] & set(upper)}
    assert not ups, f"{len(ups)} imports run back up, e.g. {sorted(ups)[:4]}"


def test_the_public_names_exist():
    assert jaxocp.__all__ and all(hasattr(jaxocp, name) for name in jaxocp.__all__)
    assert "Solution" in jaxocp.__all__ and "solve" in jaxocp.__all__
