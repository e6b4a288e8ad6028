"""The package's import structure: no import cycles between modules, and every import
between nacjax's packages goes down its layers (:data:`LAYERS`), never sideways or up.

Read from the source with ``ast``, so that imports inside functions count too."""

from __future__ import annotations

import ast
import itertools
from pathlib import Path

import nacjax

ROOT = Path(nacjax.__file__).parent

# nacjax's packages and top-level modules, lowest first: a package imports only from
# its own layer's package itself and from the layers below
LAYERS = (
    {"_host", "_mjx", "_native", "_tree", "_xla", "memory", "precision", "storage"},
    {"compile_cache", "progress", "stopping", "runs", "metrics", "acceleration", "plotting"},
    {"plants"},
    {"networks", "adaptation"},
    {"controllers"},
    {"references"},
    {"feedforward", "loops", "checkpoint", "identification", "ilc"},
    {"scenario"},
    {"experiments"},
    {"compare", "training", "tuning", "sweep", "realtime", "demo"},
    {"bench"},
    {"cli"},
    {"__main__", "__init__"},
)
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _modules() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        if "assets" in path.relative_to(ROOT).parts:
            continue
        parts = ("nacjax", *path.relative_to(ROOT).with_suffix("").parts)
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _imports(path: Path, module_level: bool) -> set[str]:
    """The nacjax modules ``path`` imports (``from a import b`` counts ``a.b`` where that
    is a module); with ``module_level``, only the imports run when it is imported."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if module_level else ast.walk(tree)
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return {n for n in found if n == "nacjax" or n.startswith("nacjax.")}


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_every_package_has_a_layer():
    packages = {_package(m) for m in _modules()}
    assert packages - set(RANK) == set(), "give every new package a layer in LAYERS"


def test_imports_go_down_the_layers():
    modules = _modules()
    bad = []
    for name, path in modules.items():
        mine = _package(name)
        for target in _imports(path, module_level=False):
            theirs = _package(target)
            if target not in modules and target.rsplit(".", 1)[0] not in modules:
                continue
            if theirs == mine or target == "nacjax":
                continue
            if RANK[theirs] >= RANK[mine]:
                way = "sideways" if RANK[theirs] == RANK[mine] else "up"
                bad.append(f"{name} imports {target} ({way})")
    assert bad == []


def test_no_private_name_is_imported_across_modules():
    modules = _modules()
    bad = []
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                if not node.module.startswith("nacjax"):
                    continue
                private = [a.name for a in node.names if a.name.startswith("_")]
                private = [p for p in private if f"{node.module}.{p}" not in modules]
                bad += [f"{name}: {node.module}.{p}" for p in private]
    assert bad == []


def test_no_import_cycles():
    modules = _modules()
    graph = {
        m: {t for t in _imports(p, module_level=True) if t in modules and t != m}
        for m, p in modules.items()
    }
    # a package imports its own __init__'s names; the package's parents are imported
    # first by Python, which is not a cycle of the code
    for m in graph:
        graph[m] -= {".".join(m.split(".")[:k]) for k in range(1, m.count(".") + 1)}
    state, cycles = {}, []

    def visit(m, stack):
        state[m] = "open"
        for t in sorted(graph[m]):
            if state.get(t) == "open":
                cycles.append(" -> ".join(stack[stack.index(t) :] + [t]))
            elif t not in state:
                visit(t, [*stack, t])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert cycles == []


def test_the_layers_name_no_package_twice():
    for a, b in itertools.combinations(LAYERS, 2):
        assert not a & b
