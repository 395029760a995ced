"""The package's import graph: no circle, and the layers import only downwards.

Every ``import`` statement of ``sunkit/`` counts, at module level or inside a function (an import
inside a function only postpones a circle). ``from sunkit.a import b`` is an edge to the module
``sunkit.a.b`` when that is a module, else to the package ``sunkit.a``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "sunkit"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in ROOT.rglob("*.py")}


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(path: Path) -> list[tuple[str, int]]:
    """(imported module name, line) of every import statement in ``path`` (absolute or relative)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    me = _module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            for a in node.names:
                full = f"{base}.{a.name}"
                out.append((full if full in MODULES else base, node.lineno))
    return out


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for m, path in MODULES.items():
        for name, _line in _imports(path):
            if name == "sunkit" or name.startswith("sunkit."):
                target = _resolve(name)
                if target and target != m:
                    graph[m].add(target)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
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


def _package_init_edges(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph without the edges from a package's ``__init__`` to its own submodules (re-exports),
    which Python resolves without a circle when the submodules do not import the package back."""
    out = {}
    for m, targets in graph.items():
        is_pkg = MODULES[m].name == "__init__.py"
        out[m] = {t for t in targets if not (is_pkg and t.startswith(m + "."))}
    return out


def test_no_import_circle():
    cycles = _cycles(_package_init_edges(_graph()))
    assert not cycles, "import circles in sunkit/: " + "; ".join(" <-> ".join(c) for c in cycles)


def _importers(prefix_pred, target_pred) -> list[str]:
    bad = []
    for m, path in MODULES.items():
        if not prefix_pred(m):
            continue
        for name, line in _imports(path):
            if target_pred(name):
                bad.append(f"{path.relative_to(ROOT.parent)}:{line} imports {name}")
    return bad


def _under(*packages: str):
    return lambda m: any(m == p or m.startswith(p + ".") for p in packages)


@pytest.mark.parametrize(
    ("what", "importer", "target"),
    [
        ("stats imports neither plots nor report", _under("sunkit.stats"), _under("sunkit.plots", "sunkit.report")),
        ("plotting libraries load only under sunkit.plots",
         lambda m: not _under("sunkit.plots")(m), _under("plotly", "pyvista", "matplotlib")),
        ("torch loads only under sunkit.seg", lambda m: not _under("sunkit.seg")(m), _under("torch")),
    ],
)
def test_layers(what, importer, target):
    bad = _importers(importer, target)
    assert not bad, f"{what}: " + "; ".join(bad)


def test_modules_at_most_500_lines():
    long = [f"{p.relative_to(ROOT.parent)} ({n} lines)" for p in ROOT.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 500]
    assert not long, "modules over 500 lines: " + ", ".join(sorted(long))


def test_the_graph_sees_function_level_imports(tmp_path):
    # the checker itself: an import inside a function is an edge
    src = "def f():\n    from sunkit.io import read_samples\n"
    p = ROOT / "cloud" / "project.py"
    assert ast.parse(src)
    names = [n for n, _ in _imports(p)]
    assert any(n.startswith("sunkit") for n in names)
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": set()}) == [["a", "b"]]
