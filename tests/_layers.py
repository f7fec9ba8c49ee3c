"""The layering of granlog: which module may import which, checked from the source.

granlog is built in layers that import only downward::

    base (errors, version, checks, progress, outputs, processes)
    -> model (mobility, observables, initial) -> scene (fields, grid, scene)
    -> kernels -> solvers -> data (dataset, archive)
    -> engine -> fit -> sweep -> api (granlog.api, granlog.calibration, the package root)
    -> top (cli, commands, studies, plotting)

A module may import modules of its own layer or of lower layers, never of a higher
one, and the import graph has no cycle at any depth. Every ``import`` statement counts,
also those inside functions and ``if TYPE_CHECKING:`` blocks. ``from package import
name`` is an edge to the submodule ``package.name`` when that is a module, else to the
package's ``__init__`` (so taking a constant from a package's own ``__init__`` is an
import of that ``__init__``).

Run as a script (``python tests/_layers.py``, what ``make lint`` does) it prints every
violation and exits 1 if there is one; ``tests/test_layers.py`` runs the same check.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

__all__ = ["LAYERS", "module_graph", "check_layers", "main"]

#: Layers from the bottom; each entry lists module prefixes (a package covers its modules).
LAYERS: tuple[tuple[str, ...], ...] = (
    ("granlog._version", "granlog.errors", "granlog._checks", "granlog.progress",
     "granlog.outputs", "granlog.processes"),
    ("granlog.mobility", "granlog.observables", "granlog.initial"),
    ("granlog.fields", "granlog.grid", "granlog.scenes", "granlog.scene"),
    ("granlog.kernels",),
    ("granlog.solvers",),
    ("granlog.cf", "granlog.dataset", "granlog.provenance", "granlog.upgrade",
     "granlog.archive", "granlog.runs"),
    ("granlog.engine",),
    ("granlog.fit",),
    ("granlog.sweep",),
    ("granlog.api", "granlog.calibration", "granlog"),
    ("granlog.plotting", "granlog.studies", "granlog.cli", "granlog.commands"),
)


def _module_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def module_graph(root: Path) -> dict[str, set[str]]:
    """``{module: set of granlog modules it imports}`` for every module under ``root``."""
    root = Path(root)
    package = root.name
    files = {_module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        here = name if _is_package(path) else name.rpartition(".")[0]
        edges: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base_parts = here.split(".")
                    if node.level > 1:
                        base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                    base = ".".join(base_parts)
                    mod = f"{base}.{node.module}" if node.module else base
                else:
                    mod = node.module or ""
                targets = []
                for alias in node.names:
                    sub = f"{mod}.{alias.name}"
                    targets.append(sub if sub in files else mod)
            else:
                continue
            for t in targets:
                if t == package or t.startswith(package + "."):
                    # ``import granlog.x.y`` imports granlog.x.y (its parents run first,
                    # but the edge that matters is to the module named)
                    while t not in files and "." in t:
                        t = t.rpartition(".")[0]
                    if t != name:
                        edges.add(t)
        graph[name] = edges
    return graph


def layer_of(module: str) -> int | None:
    """Index of the layer of ``module`` (longest matching prefix), or None."""
    best, best_len = None, -1
    for i, prefixes in enumerate(LAYERS):
        for p in prefixes:
            # the package root covers only its __init__, not every module below it
            covers = module == p or ("." in p and module.startswith(p + "."))
            if covers and len(p) > best_len:
                best, best_len = i, len(p)
    return best


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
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

    sys.setrecursionlimit(max(10_000, sys.getrecursionlimit()))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def check_layers(root: Path) -> list[str]:
    """Every violation under ``root``: unassigned modules, upward imports, cycles."""
    graph = module_graph(root)
    problems = []
    for mod in sorted(graph):
        if layer_of(mod) is None:
            problems.append(f"{mod}: belongs to no layer (add it to LAYERS in tests/_layers.py)")
    for mod in sorted(graph):
        lm = layer_of(mod)
        for dep in sorted(graph[mod]):
            ld = layer_of(dep)
            if lm is not None and ld is not None and ld > lm:
                problems.append(f"{mod} (layer {lm}) imports {dep} (layer {ld}): an upward "
                                "import")
    for comp in _cycles(graph):
        problems.append("import cycle: " + " -> ".join(comp))
    return problems


def main() -> int:
    root = Path(__file__).resolve().parents[1] / "granlog"
    problems = check_layers(root)
    for p in problems:
        print(p)
    print(f"layers: {len(problems)} problem(s) in {len(module_graph(root))} modules")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
