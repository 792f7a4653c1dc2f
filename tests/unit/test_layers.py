"""The package's layers, written down once, and held: no import cycle, no import from a lower layer to a
higher one, every module on a named layer.

Imports are read from the source (``ast``), those inside functions included: a lazy import that runs up a
layer is still an arrow up. ``from pkg import name`` counts as an import of ``pkg.name`` where that is a
module. A module may import its own layer and the layers below it.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: bottom to top; each layer is a tuple of module prefixes (a module belongs to its longest match)
LAYERS: tuple[tuple[str, ...], ...] = (
    ("opencsi", "opencsi._version", "opencsi.errors"),  # the package, its version, the exception tree
    ("opencsi.core",),  # lifecycle, geometry, paths, progress, executors, statistics
    ("opencsi.parts", "opencsi.floors"),  # the seams, part-name tables and plugin specs; floor images
    ("opencsi.config",),  # TOML tables and parser (below every part: parts are chosen by config)
    ("opencsi.formats",),  # srsLTE files, radio-map folders, HDF5 stores, features, the release
    ("opencsi.twin", "opencsi.hardware"),  # the backends: simulated and real
    ("opencsi.registry",),  # the assembly: parts by name, make_rig
    ("opencsi.acquisition", "opencsi.preprocessing"),  # the survey and its followers; CSI -> features
    ("opencsi.localization", "opencsi.plots"),  # localizers and training; figures and report pages
    ("opencsi.experiments",),  # splits, tasks, runner, verdicts, benchmark
    ("opencsi.workbench",),  # the follower workbench
    ("opencsi.testing",),  # the checkers of every kind of part
    ("opencsi.mission",),  # the demo
    # programs: the CLI, the Python API (a command called from Python), and the stand-ins run as
    # ``python -m`` (they assemble parts like a command)
    (
        "opencsi.commands",
        "opencsi.__main__",
        "opencsi.api",
        "opencsi.twin.srsue",
        "opencsi.twin.channel.__main__",
    ),
)


def _modules() -> dict[str, Path]:
    """Every module of the package, by dotted name (``twin/`` and ``hardware/`` as installed)."""
    found: dict[str, Path] = {}
    for top, prefix in (("opencsi", "opencsi"), ("twin", "opencsi.twin"), ("hardware", "opencsi.hardware")):
        base = ROOT / top
        for path in base.rglob("*.py"):
            rel = path.relative_to(base)
            if rel.parts[0] in ("assets", "twin", "hardware") and top == "opencsi":
                continue  # links to the top-level folders, read as themselves above
            parts = [prefix, *rel.with_suffix("").parts]
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def _imports(path: Path, modules: dict[str, Path], name: str) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, *([base] if base else [])])
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in modules:  # `import opencsi.twin.channel.twin as x` -> that module
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def _layer(name: str) -> int | None:
    best: tuple[int, int] | None = None
    for i, prefixes in enumerate(LAYERS):
        for p in prefixes:
            if (name == p or name.startswith(p + ".")) and (best is None or len(p) > best[1]):
                best = (i, len(p))
    return None if best is None else best[0]


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(path, modules, name) for name, path in modules.items()}


def test_every_module_is_on_a_named_layer():
    assert [m for m in _graph() if _layer(m) is None] == []


def test_no_module_imports_a_higher_layer():
    graph = _graph()
    up = [
        f"{m} (layer {_layer(m)}) imports {t} (layer {_layer(t)})"
        for m, targets in sorted(graph.items())
        for t in sorted(targets)
        if _layer(t) > _layer(m)
    ]
    assert up == []


def test_the_import_graph_has_no_cycle():
    graph = _graph()
    # Tarjan's strongly connected components: any component of more than one module is a cycle
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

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
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert cycles == []


def test_the_checker_sees_an_arrow_up_and_a_cycle(tmp_path):
    # the reader itself: a lazy import inside a function and a relative import are both found
    src = tmp_path / "m.py"
    src.write_text("def f():\n    from opencsi import registry\nfrom . import rig\n", encoding="utf-8")
    modules = {"opencsi.core.m": src, "opencsi.registry": src, "opencsi.core.rig": src, "opencsi": src}
    assert _imports(src, modules, "opencsi.core.m") == {"opencsi.registry", "opencsi.core.rig"}
    assert _layer("opencsi.registry") > _layer("opencsi.core.m")
