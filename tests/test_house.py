"""The house drawn from the imports: the layers, no cycle, no arrow back up, and modules and classes of a size that
reads (docs/design.md, "The house").

Every import is counted, a function's own included (the project defers heavy ones into functions), from the source
files themselves.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOP = ("models", "analysis", "fmu", "cosim")
#: the layers, bottom first: a module may import its own layer and those below it, never one above
LAYERS = [
    ("models",),
    ("analysis",),
    ("fmu",),
    ("cosim", "cosim.errors"),
    ("cosim.config",),
    ("cosim.control",),
    ("cosim.sim",),
    ("cosim.batch",),
    ("cosim.cli",),
    ("cosim.api",),
]
MAX_MODULE_LINES = 450
MAX_CLASS_LINES = 250


def _modules() -> dict[str, Path]:
    out = {}
    for top in TOP:
        for path in sorted((ROOT / top).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(path: Path, name: str) -> set[str]:
    """The project modules that module ``name`` imports (``from pkg import module`` names the module)."""
    found = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(
                    package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else [])
                )
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        for t in targets:
            t = t.removeprefix("sprayer_cosim.")
            if t in MODULES and t != name:
                found.add(t)
    return found


GRAPH = {name: _imports(path, name) for name, path in MODULES.items()}


def _layer(name: str) -> int:
    best, depth = None, -1
    for i, prefixes in enumerate(LAYERS):
        for p in prefixes:
            if (name == p or name.startswith(p + ".")) and len(p) > depth:
                best, depth = i, len(p)
    assert best is not None, f"{name} is in no layer"
    return best


def test_no_import_runs_back_up_a_layer():
    up = [
        (a, b) for a, bs in GRAPH.items() for b in bs if _layer(b) > _layer(a) and not MODULES[b].name == "__init__.py"
    ]
    assert not up, f"imports that run back up: {sorted(up)}"


def test_no_two_modules_import_each_other_and_there_is_no_cycle():
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in GRAPH:
        if v not in index:
            visit(v)
    packages = {n for n, p in MODULES.items() if p.name == "__init__.py"}
    cycles = [c for c in cycles if not set(c) & packages]  # a package's __init__ re-exporting its own modules
    assert not cycles, f"import cycles: {cycles}"


def test_cosim_has_sub_packages_and_analysis_and_models_keep_their_distance():
    subs = {n for n, p in MODULES.items() if p.name == "__init__.py" and n.count(".") == 1 and n.startswith("cosim.")}
    assert subs >= {"cosim.config", "cosim.control", "cosim.sim", "cosim.batch"}
    assert not [n for n in GRAPH if n.startswith("analysis") and any(b.startswith("cosim") for b in GRAPH[n])]
    assert not [n for n in GRAPH if n.startswith("models") and any(not b.startswith("models") for b in GRAPH[n])]


@pytest.mark.parametrize("name", sorted(MODULES))
def test_modules_and_classes_stay_a_size_that_reads(name):
    text = MODULES[name].read_text()
    assert len(text.splitlines()) <= MAX_MODULE_LINES, f"{name}: {len(text.splitlines())} lines"
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ClassDef):
            size = node.end_lineno - node.lineno + 1
            assert size <= MAX_CLASS_LINES, f"{name}.{node.name}: {size} lines"
