"""The README's headline figures are the committed reports' own: every count (129/130), rate (99.2 %),
p-value and joint jump in a row of its table appears, as written, in the report that row links."""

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
