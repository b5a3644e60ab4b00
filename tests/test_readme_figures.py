"""The README's headline figures are the committed reports' own: every count (129/130), rate (99.2 %),
p-value and joint jump in a row of its table appears, as written, in the report that row links; so do the
catalogue tables docs/library.md copies."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FIGURE = re.compile(r"\d+/\d+|\d+\.\d+(?= ?%)|(?<=p = )[\d.]+|\d+\.\d+(?= rad)")


def _headline_rows() -> list[tuple[str, str]]:
    section = (REPO / "README.md").read_text().split("## Headline figures", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        link = re.search(r"\]\((bench/results/[^)]+\.md)\)", line)
        if line.startswith("|") and link:
            rows.append((line.split("|")[2], link.group(1)))
    return rows


def test_the_table_has_rows():
    assert len(_headline_rows()) >= 4


def test_every_headline_figure_is_in_its_report():
    missing = []
    for cell, report in _headline_rows():
        text = (REPO / report).read_text()
        missing += [f"{report}: {f}" for f in FIGURE.findall(cell) if f not in text]
    assert not missing, missing


def test_the_catalogue_tables_of_docs_library_are_the_reports():
    """docs/library.md copies the catalogue report's tables (its first one, and before/after): each of their
    rows is a row of bench/results/catalogue.md, so a re-measured report shows up here."""
    page = (REPO / "docs" / "library.md").read_text()
    section = page.split("### How fast the page is", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| ") and not line.startswith("| |")]
    report = (REPO / "bench" / "results" / "catalogue.md").read_text()
    current = re.split(r"\n## [^\n]*earlier", report, flags=re.IGNORECASE)[0]  # earlier runs are kept below
    assert len(rows) >= 8 and [r for r in rows if r not in current] == []


def test_the_scale_table_of_docs_library_is_the_reports():
    """docs/library.md copies bench/results/scale.md's table: each of its rows is a row of the report."""
    section = (REPO / "docs" / "library.md").read_text().split("## Library scale", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| ") and not line.startswith("| |")]
    report = (REPO / "bench" / "results" / "scale.md").read_text()
    assert len(rows) >= 8 and [r for r in rows if r not in report] == []
