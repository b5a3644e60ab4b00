"""The import graph of the first-party packages: no cycles, and every layer imports only downwards.

The packages are those ``pyproject.toml`` ships (``[tool.setuptools] packages`` and
``package-dir``), and beside them the studies (``bench/studies``, not installed, run as scripts: each
is the top-level module named after its file). Modules are parsed with ``ast``, nothing is imported.
An import of ``a.b.c`` also runs the ``__init__`` of ``a`` and ``a.b``, so it is an edge to those
packages too (except to packages that enclose the importing module, which are already being
imported). Every import counts, for cycles and for layering alike, wherever it is written: at module
level, inside a function (it runs when called) or under ``if TYPE_CHECKING:`` (a type checker follows
it, and the two files can no longer be read apart). A cycle is reported file by file, each edge with
the line and the kind of its import.

Layers, bottom up: ``skillmotion_spec`` → ``skillmotion_io`` → ``skillmotion_composer``, ``skillmotion_runner``
(independent of each other) → ``skillmotion_viewer`` and the application packages (every other
package: the CLI application, the benchmarks, the motion sources). Upper layers reach
lower ones by import and lower ones reach upper ones only through entry points.
"""

from __future__ import annotations

import ast
import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

LIBRARY_LAYERS = ("skillmotion_spec", "skillmotion_io", "skillmotion_composer", "skillmotion_runner", "skillmotion_viewer")
STUDIES = ROOT / "bench" / "studies"

# Cycles still being taken apart, by the package that holds them: any cycle whose modules all lie in
# one of these packages is allowed, with the reason; one that no longer exists fails the test, so that
# its entry is removed.
KNOWN_CYCLES: dict[str, str] = {}

MODULE, FUNCTION, TYPE_CHECKING = "module level", "inside a function", "under TYPE_CHECKING"


@dataclass(frozen=True)
class Import:
    module: str  # the importing module
    target: str  # the first-party module or package imported
    line: int
    kind: str  # MODULE, FUNCTION or TYPE_CHECKING

    @property
    def module_level(self) -> bool:
        """Whether the import runs when its module is imported."""
        return self.kind == MODULE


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


def studies() -> dict[str, Path]:
    """Each study's module name (its file's stem: ``python bench/studies/x.py`` puts its folder on the
    path) -> its file."""
    return {path.stem: path for path in sorted(STUDIES.glob("*.py"))}


@cache
def sources() -> dict[str, Path]:
    """Every module parsed: the installed ones and the studies."""
    installed, scripts = modules(), studies()
    assert not set(installed) & set(scripts), "a study is named like an installed module"
    return {**installed, **scripts}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _walk(node: ast.AST, kind: str, out: list[tuple[ast.Import | ast.ImportFrom, str]]) -> None:
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.If) and _is_type_checking(child.test):
            for sub in child.body:
                _walk_stmt(sub, TYPE_CHECKING, out)
            for sub in child.orelse:
                _walk_stmt(sub, kind, out)
            continue
        _walk_stmt(child, kind, out)


def _walk_stmt(node: ast.AST, kind: str, out: list[tuple[ast.Import | ast.ImportFrom, str]]) -> None:
    if isinstance(node, ast.Import | ast.ImportFrom):
        out.append((node, kind))
        return
    inner = FUNCTION if kind == MODULE and isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda) \
        else kind
    _walk(node, inner, out)


@cache
def statements(module: str) -> tuple[tuple[ast.Import | ast.ImportFrom, str], ...]:
    """Every import statement of ``module`` with its kind, in the order written."""
    path = sources()[module]
    found: list[tuple[ast.Import | ast.ImportFrom, str]] = []
    _walk(ast.parse(path.read_text(), filename=str(path)), MODULE, found)
    return tuple(found)


def _resolve(module: str, is_package: bool, node: ast.Import | ast.ImportFrom) -> list[str]:
    """The first-party modules an import statement names (``from a import b``: ``a.b`` when a module)."""
    known = sources()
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
    known = sources()
    out = []
    for module, path in known.items():
        for node, kind in statements(module):
            for name in _resolve(module, path.name == "__init__.py", node):
                parts = name.split(".")
                # the module itself and the packages that import runs (not those enclosing the importer)
                for i in range(len(parts), 0, -1):
                    target = ".".join(parts[:i])
                    if target == module or module.startswith(target + "."):
                        break
                    if target in known:
                        out.append(Import(module, target, node.lineno, kind))
    return tuple(out)


def _components(edges: dict[str, set[str]]) -> list[set[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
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
    return components


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Each strongly connected component with more than one module, as one cycle through it."""
    return [_one_cycle(sorted(c)[0], c, edges) for c in _components(edges)]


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
    apps = {top for top in {m.split(".")[0] for m in sources()} if top not in LIBRARY_LAYERS}
    return {
        "skillmotion_spec": {"skillmotion_io", "skillmotion_composer", "skillmotion_runner", "skillmotion_viewer", *apps},
        "skillmotion_io": {"skillmotion_composer", "skillmotion_runner", "skillmotion_viewer", *apps},
        "skillmotion_composer": {"skillmotion_runner", "skillmotion_viewer", *apps},
        "skillmotion_runner": {"skillmotion_composer", "skillmotion_viewer", *apps},
        "skillmotion_viewer": apps,
    }.get(importer, set())


@pytest.mark.slow
def test_packages_are_found():
    tops = {m.split(".")[0] for m in modules()}
    assert set(LIBRARY_LAYERS) <= tops
    assert "skillmotion_io.codecs.zarr_asset" in modules()
    assert any(i.target.startswith("skillmotion_io.") for i in imports())
    kinds = {i.kind for i in imports()}
    assert kinds == {MODULE, FUNCTION, TYPE_CHECKING}, kinds
    assert "recovery_trial" in studies() and not any("studies" in m for m in modules())
    assert any(i.module == "fall_lead" and i.target == "fall_calibration" for i in imports())


def _edge_text(a: str, b: str) -> str:
    """Where ``a`` imports ``b``: each line and kind of import."""
    where = sorted({(i.line, i.kind) for i in imports() if i.module == a and i.target == b})
    path = sources()[a].relative_to(ROOT)
    return f"{a} -> {b} ({', '.join(f'{path}:{line} {kind}' for line, kind in where)})"


def _known(component: set[str]) -> str | None:
    return next((p for p in KNOWN_CYCLES if all(m == p or m.startswith(p + ".") for m in component)), None)


def test_no_import_cycles():
    edges: dict[str, set[str]] = {}
    for imp in imports():
        edges.setdefault(imp.module, set()).add(imp.target)
    components = _components(edges)
    reports = []
    for component in components:
        if _known(component) is None:
            cycle = _one_cycle(sorted(component)[0], component, edges)
            reports.append("\n  ".join(_edge_text(a, b) for a, b in zip(cycle, cycle[1:])))
    assert not reports, "import cycles (every import counts):\n  " + "\n\n  ".join(reports)
    held = {_known(c) for c in components}
    stale = sorted(set(KNOWN_CYCLES) - held)
    assert not stale, f"no cycle is left in {stale}: remove them from KNOWN_CYCLES"


def test_a_cycle_is_found_at_every_import_level():
    """Imports under TYPE_CHECKING and inside functions are edges too (the kinds the cycles between
    skillmotion_composer.plan and skillmotion_composer.vocabulary, and between the two kinematics modules, went through)."""
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(edges) == [["a", "b", "c", "a"]]
    tree = ast.parse("import typing\nif typing.TYPE_CHECKING:\n    import y\nelse:\n    import x\n"
                     "def f():\n    import z\n    if True:\n        import w\n")
    found: list[tuple[ast.Import | ast.ImportFrom, str]] = []
    _walk(tree, MODULE, found)
    assert [(n.names[0].name, kind) for n, kind in found] == [
        ("typing", MODULE), ("y", TYPE_CHECKING), ("x", MODULE), ("z", FUNCTION), ("w", FUNCTION)]


def test_studies_import_the_installed_suite_and_nothing_installed_imports_them():
    """A study imports ``skillmotion_bench``, never the ``bench`` folder (which would load every module it
    reaches a second time, under another name, and run only from the repository root)."""
    package_dir = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    folders = {Path(d).parts[0] for name, d in package_dir.items() if name and Path(d).parts[0] != name}
    assert "bench" in folders
    wrong = []
    for module in sources():
        for node, _ in statements(module):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            if not getattr(node, "level", 0) and any(n.split(".")[0] in folders for n in names):
                wrong.append(f"{sources()[module].relative_to(ROOT)}:{node.lineno} imports {names[0]}")
    assert not wrong, "imports naming a folder, not its installed package:\n" + "\n".join(wrong)
    installed_importing_studies = sorted(f"{i.module} imports {i.target}" for i in imports()
                                         if i.module in modules() and i.target in studies())
    assert not installed_importing_studies


def test_layers_import_only_downwards():
    bad: dict[tuple[str, int], Import] = {}  # one line per statement: its most specific target
    for imp in imports():
        top, target_top = imp.module.split(".")[0], imp.target.split(".")[0]
        key = (imp.module, imp.line)
        if target_top in forbidden(top) and len(imp.target) > len(bad[key].target if key in bad else ""):
            bad[key] = imp
    lines = [f"{sources()[imp.module].relative_to(ROOT)}:{imp.line}: {imp.module} imports {imp.target}"
             f" ({imp.kind})" for imp in bad.values()]
    assert not lines, "layering violations:\n" + "\n".join(sorted(lines))


RECOVERY = "skillmotion_runner.recovery"
RUNNER_FRONT_ENDS = {"skillmotion_runner.cli"}  # offers --recover: hands recovering jobs to the recovery package


def _reachable(start: str, edges: dict[str, set[str]]) -> dict[str, str]:
    """Every module ``start`` imports, directly or through others, each with the module it was reached from."""
    came: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(edges.get(v, ())):
                if w not in came and w != start:
                    came[w] = v
                    nxt.append(w)
        frontier = nxt
    return came


def test_the_runner_core_never_imports_recovery():
    """Stepping, trackers, falls, logs, jobs, batch, execute, routing and the rest of the runner's core run
    routed and plain episodes without the recovery package: none of them reaches it by any chain of
    imports, at any level (module, function, TYPE_CHECKING). Only the command line offers ``--recover``."""
    edges: dict[str, set[str]] = {}
    for imp in imports():
        edges.setdefault(imp.module, set()).add(imp.target)
    core = sorted(m for m in modules() if m.startswith("skillmotion_runner") and not m.startswith(RECOVERY)
                  and m not in RUNNER_FRONT_ENDS)
    for name in ("stepping", "falls", "jobs", "batch", "execute", "routing", "routed", "trackers", "logs"):
        assert f"skillmotion_runner.{name}" in core, name
    bad = []
    for module in core:
        came = _reachable(module, edges)
        for target in sorted(t for t in came if t == RECOVERY or t.startswith(RECOVERY + ".")):
            chain = [target]
            while chain[-1] != module:
                chain.append(came[chain[-1]])
            bad.append(" -> ".join(reversed(chain)))
            break
    assert not bad, "the runner's core reaches the recovery package:\n" + "\n".join(bad)
    assert any(i.module == "skillmotion_runner.cli" and i.target.startswith(RECOVERY) for i in imports())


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
