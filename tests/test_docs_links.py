"""The README and the pages under docs/ stay true to the tree as files move: every relative link points at a
file that exists and every anchor into a Markdown page names one of its headings; every module the prose
names (`skillmotion_runner.routing`) or a Python example imports exists under its installed name; every
repository file the prose names (`runner/stepping.py`) exists."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^\s*(```|~~~)")
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
FOLDERS = {name: REPO / folder for name, folder in PYPROJECT["tool"]["setuptools"]["package-dir"].items() if name}
INSTALLED = {p.split(".")[0] for p in PYPROJECT["tool"]["setuptools"]["packages"]}  # the top-level import names
ENTRY_POINT_GROUPS = set(PYPROJECT["project"]["entry-points"])  # skillmotion.commands, ...: not modules
NOT_CHOSEN = {f"skillmotion.{short}" for short in ("composer", "runner", "viewer", "sources")}  # the layout's why
MODULE = re.compile(r"(?<![\w.])(skillmotion(?:_[a-z]+)?(?:\.[A-Za-z_]\w*)+)")
FILE = re.compile(r"(?<![\w./-])((?:[\w-]+/)+[\w.-]+\.(?:py|json|md|txt|toml))(?![\w/])")


def _prose(text: str) -> list[str]:
    """The lines outside fenced code blocks, with inline code spans removed (commands in them are not links)."""
    lines, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
        elif not fenced:
            lines.append(re.sub(r"`[^`]*`", "", line))
    return lines


def _anchors(page: Path) -> set[str]:
    """The heading anchors a Markdown renderer gives ``page`` (lower case, punctuation dropped, spaces to
    hyphens; a repeated heading gets -1, -2, ...)."""
    seen: dict[str, int] = {}
    out = set()
    fenced = False
    for line in page.read_text().splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        m = None if fenced else re.match(r"#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m:
            slug = re.sub(r"[^\w\- ]", "", m.group(1).replace("`", "").strip().lower()).replace(" ", "-")
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def _links(page: Path) -> list[str]:
    return [m.group(1) for line in _prose(page.read_text()) for m in LINK.finditer(line)]


def test_there_are_pages_and_links():
    assert len(PAGES) > 5 and all(_links(p) for p in PAGES), [p.name for p in PAGES if not _links(p)]


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(REPO).as_posix() for p in PAGES])
def test_every_relative_link_resolves(page):
    broken = []
    for target in _links(page):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto: ... : not a file of this repository
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(f"{target}: no heading #{anchor} in {dest.relative_to(REPO)}")
        elif REPO not in dest.parents and dest != REPO:
            broken.append(f"{target}: outside the repository")
    assert not broken, broken


def _module_exists(dotted: str) -> bool:
    """Whether ``dotted`` is a module of this repository by its installed name, or an attribute of one."""
    top, *rest = dotted.split(".")
    if top not in INSTALLED:
        return False
    root = FOLDERS.get(top, REPO / top)
    for k in range(len(rest), -1, -1):  # the longest prefix that is a module; one name may follow it
        path = root.joinpath(*rest[:k])
        source = path / "__init__.py" if (path / "__init__.py").exists() else path.with_suffix(".py")
        if source.exists():
            if k == len(rest):
                return True
            return k == len(rest) - 1 and re.search(rf"\b{rest[-1]}\b", source.read_text()) is not None
    return False


def _code_spans(page: Path) -> list[str]:
    spans, fenced = [], False
    for line in page.read_text().splitlines():
        if FENCE.match(line):
            fenced = not fenced
        elif not fenced:  # a link's text is judged by its target (test_every_relative_link_resolves)
            spans += re.findall(r"`([^`]+)`", LINK.sub("", line))
    return spans


def _python_imports(page: Path) -> list[str]:
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)
    return [m.group(1) for b in blocks for m in re.finditer(r"^\s*(?:from|import)\s+([\w.]+)", b, flags=re.M)]


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(REPO).as_posix() for p in PAGES])
def test_named_modules_and_files_exist(page):
    missing = []
    for span in _code_spans(page):
        for name in MODULE.findall(span):
            if name not in ENTRY_POINT_GROUPS and name not in NOT_CHOSEN and not _module_exists(name):
                missing.append(f"module {name}")
        for path in FILE.findall(span):
            if not (REPO / path).exists() and not (page.parent / path).exists():
                missing.append(f"file {path}")
    for name in _python_imports(page):
        if name.split(".")[0].startswith("skillmotion") and not _module_exists(name):
            missing.append(f"import {name}")
        elif name.split(".")[0] in {"composer", "runner", "viewer", "sources", "spec", "bench"}:
            missing.append(f"import {name}: a folder name, not the installed name")
    assert not missing, missing
