"""The import graph of the first-party packages: no cycles, and every layer imports only downwards.

The packages are those ``pyproject.toml`` ships (``[tool.setuptools] packages`` and
``package-dir``); their modules are parsed with ``ast``, nothing is imported. An import
of ``a.b.c`` also runs the ``__init__`` of ``a`` and ``a.b``, so it is an edge to those
packages too (except to packages that enclose the importing module, which are already
being imported). For cycles only module-level imports count (an import inside a function
runs when it is called); imports under ``if TYPE_CHECKING:`` never run and count for
neither. For layering every import counts, wherever it is written.

Layers, bottom up: ``skillmotion_spec`` → ``skillmotion_io`` → ``composer``, ``runner``
(independent of each other) → ``viewer`` and the application packages (every other
package: the CLI application, the benchmarks, the motion sources). Upper layers reach
lower ones by import and lower ones reach upper ones only through entry points.
"""

from __future__ import annotations

import ast
import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

LIBRARY_LAYERS = ("skillmotion_spec", "skillmotion_io", "composer", "runner", "viewer")


@dataclass(frozen=True)
class Import:
    module: str  # the importing module
    target: str  # the first-party module or package imported
    line: int
    module_level: bool


def _package_dir(name: str, package_dir: dict[str, str]) -> Path:
    """Where setuptools finds package ``name`` (``package-dir`` maps a top-level name or "")."""
    top, *rest = name.split(".")
    if top in package_dir:
        return (ROOT / package_dir[top]).joinpath(*rest).resolve()
    return (ROOT / package_dir.get("", ".")).joinpath(top, *rest).resolve()


@cache
def modules() -> dict[str, Path]:
    """Every first-party module name -> its file (a package is its ``__init__.py``).

    Each top-level package pyproject lists is walked; a file counts when every directory
    between it and the package is a package too (has an ``__init__.py`` or is listed).
    """
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    package_dir: dict[str, str] = setuptools.get("package-dir", {})
    listed = {_package_dir(name, package_dir) for name in setuptools["packages"]}
    out: dict[str, Path] = {}
    for top in sorted({name.split(".")[0] for name in setuptools["packages"]}):
        directory = _package_dir(top, package_dir)
        for path in sorted(directory.rglob("*.py")):
            parts = path.relative_to(directory).parts
            dirs = [directory.joinpath(*parts[:i]) for i in range(1, len(parts))]
            if any(not (d / "__init__.py").is_file() and d not in listed for d in dirs):
                continue
            name = ".".join([top, *parts[:-1]] + ([] if parts[-1] == "__init__.py" else [path.stem]))
            out[name] = path
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _walk(node: ast.AST, module_level: bool, out: list[tuple[ast.Import | ast.ImportFrom, bool]]) -> None:
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.If) and _is_type_checking(child.test):
            for sub in child.orelse:
                _walk_stmt(sub, module_level, out)
            continue
        _walk_stmt(child, module_level, out)


def _walk_stmt(node: ast.AST, module_level: bool, out: list[tuple[ast.Import | ast.ImportFrom, bool]]) -> None:
    if isinstance(node, ast.Import | ast.ImportFrom):
        out.append((node, module_level))
        return
    inner = module_level and not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
    _walk(node, inner, out)


def _resolve(module: str, is_package: bool, node: ast.Import | ast.ImportFrom) -> list[str]:
    """The first-party modules an import statement names (``from a import b``: ``a.b`` when a module)."""
    known = modules()
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    base = node.module or ""
    if node.level:
        package = module.split(".") if is_package else module.split(".")[:-1]
        package = package[: len(package) - (node.level - 1)]
        base = ".".join([*package, base] if base else package)
    names = [base]
    names += [f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in known]
    return names


@cache
def imports() -> tuple[Import, ...]:
    known = modules()
    out = []
    for module, path in known.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        found: list[tuple[ast.Import | ast.ImportFrom, bool]] = []
        _walk(tree, True, found)
        for node, module_level in found:
            for name in _resolve(module, path.name == "__init__.py", node):
                parts = name.split(".")
                # the module itself and the packages that import runs (not those enclosing the importer)
                for i in range(len(parts), 0, -1):
                    target = ".".join(parts[:i])
                    if target == module or module.startswith(target + "."):
                        break
                    if target in known:
                        out.append(Import(module, target, node.lineno, module_level))
    return tuple(out)


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each as one cycle through it."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(component)

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return [_one_cycle(sorted(c)[0], c, edges) for c in components]


def _one_cycle(start: str, component: set[str], edges: dict[str, set[str]]) -> list[str]:
    """A shortest path from ``start`` back to itself inside ``component`` (breadth first)."""
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(edges.get(v, ()) & component):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if w not in previous:
                    previous[w] = v
                    nxt.append(w)
        frontier = nxt
    return sorted(component)


def forbidden(importer: str) -> set[str]:
    """Top-level packages that ``importer``'s top-level package must not import."""
    apps = {top for top in {m.split(".")[0] for m in modules()} if top not in LIBRARY_LAYERS}
    return {
        "skillmotion_spec": {"skillmotion_io", "composer", "runner", "viewer", *apps},
        "skillmotion_io": {"composer", "runner", "viewer", *apps},
        "composer": {"runner", "viewer", *apps},
        "runner": {"composer", "viewer", *apps},
        "viewer": apps,
    }.get(importer, set())


def test_packages_are_found():
    tops = {m.split(".")[0] for m in modules()}
    assert set(LIBRARY_LAYERS) <= tops
    assert "skillmotion_io.codecs.zarr_asset" in modules()
    assert any(i.target.startswith("skillmotion_io.") for i in imports())


def test_no_import_cycles():
    edges: dict[str, set[str]] = {}
    for imp in imports():
        if imp.module_level:
            edges.setdefault(imp.module, set()).add(imp.target)
    cycles = _cycles(edges)
    assert not cycles, "import cycles (module-level imports):\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_layers_import_only_downwards():
    bad: dict[tuple[str, int], Import] = {}  # one line per statement: its most specific target
    for imp in imports():
        top, target_top = imp.module.split(".")[0], imp.target.split(".")[0]
        key = (imp.module, imp.line)
        if target_top in forbidden(top) and len(imp.target) > len(bad[key].target if key in bad else ""):
            bad[key] = imp
    lines = [f"{modules()[imp.module].relative_to(ROOT)}:{imp.line}: {imp.module} imports {imp.target}"
             f"{'' if imp.module_level else ' (inside a function)'}" for imp in bad.values()]
    assert not lines, "layering violations:\n" + "\n".join(sorted(lines))


def _imported(prefix: str, *, module_level_only: bool = False) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for imp in imports():
        if (imp.module == prefix or imp.module.startswith(prefix + ".")) and (imp.module_level or not
                                                                              module_level_only):
            out.setdefault(imp.module, set()).add(imp.target)
    return out


def test_core_codecs_and_converter_interface_stay_below_what_uses_them():
    for module, targets in _imported("skillmotion_io.core").items():
        outside = {t for t in targets if t.startswith("skillmotion_io") and not t.startswith("skillmotion_io.core")}
        assert outside <= {"skillmotion_io.jsonutil"}, (module, outside)
    for module, targets in _imported("skillmotion_io.codecs", module_level_only=True).items():
        assert not {t for t in targets if t.startswith(("skillmotion_io.validation", "skillmotion_io.io"))}, module
    formats = {m for m in modules() if m.startswith("skillmotion_io.converters.")} - {
        "skillmotion_io.converters.base", "skillmotion_io.converters.registry"}
    for interface in ("skillmotion_io.converters.base", "skillmotion_io.converters.registry"):
        assert not _imported(interface).get(interface, set()) & formats, interface
