"""Small modules and functions, checked as code: no module over 500 lines, no function over 80.

Every module the import-graph test parses counts (the installed packages and the studies). A
function's length runs from its ``def`` to its last line, nested functions and classes included.
The exceptions are named here, each with its reason: a table of data, or code being split right
now; one that no longer exceeds the limit fails the test, so that its entry is removed.
"""

from __future__ import annotations

import ast

import pytest
from test_import_graph import ROOT, sources

MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80

# path relative to the repository -> reason
MODULE_EXCEPTIONS: dict[str, str] = {}
# "path:function" (a method as "path:Class.method") -> reason
FUNCTION_EXCEPTIONS: dict[str, str] = {
    "skillmotion_io/validation/evidence_checks.py:_entry_findings": "to split: the validation package is "
                                                                    "being rewritten",
}


def _functions(tree: ast.Module) -> list[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
    """Every function and method with its qualified name (``Class.method``, ``outer.inner``)."""
    out: list[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                out.append((prefix + child.name, child))
                visit(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(tree, "")
    return out


def measured() -> tuple[dict[str, int], dict[str, int]]:
    """Lines of every module over the limit, and of every function over it."""
    long_modules, long_functions = {}, {}
    for path in sources().values():
        rel = str(path.relative_to(ROOT))
        text = path.read_text()
        if (n := len(text.splitlines())) > MAX_MODULE_LINES:
            long_modules[rel] = n
        for name, node in _functions(ast.parse(text, filename=rel)):
            assert node.end_lineno is not None
            if (n := node.end_lineno - node.lineno + 1) > MAX_FUNCTION_LINES:
                long_functions[f"{rel}:{name}"] = n
    return long_modules, long_functions


def test_functions_are_found_with_their_length():
    tree = ast.parse("class A:\n    def f(self):\n        def g():\n            pass\n        return g\n"
                     "async def h():\n    pass\n")
    assert [(name, node.end_lineno - node.lineno + 1) for name, node in _functions(tree)] == [
        ("A.f", 4), ("A.f.g", 2), ("h", 2)]
    modules, _ = measured()
    assert all(n > MAX_MODULE_LINES for n in modules.values())
    assert len(sources()) > 100


@pytest.mark.slow
def test_no_module_over_500_lines_and_no_function_over_80():
    modules, functions = measured()
    over = [f"{m}: {n} lines" for m, n in sorted(modules.items()) if m not in MODULE_EXCEPTIONS]
    over += [f"{f}: {n} lines" for f, n in sorted(functions.items()) if f not in FUNCTION_EXCEPTIONS]
    assert not over, (f"over {MAX_MODULE_LINES} lines a module or {MAX_FUNCTION_LINES} a function "
                      "(split it, or name a table of data in the exceptions):\n" + "\n".join(over))


@pytest.mark.slow
def test_every_exception_is_still_needed():
    modules, functions = measured()
    stale = sorted(set(MODULE_EXCEPTIONS) - set(modules)) + sorted(set(FUNCTION_EXCEPTIONS) - set(functions))
    assert not stale, "within the limits now, remove from the exceptions: " + ", ".join(stale)
