"""The CHOREO paper's published figures, for the 'paper' columns of every bench report.

The figures live in ``paper_figures.json`` beside this module (copied once from the paper's
tables; nothing outside the project is read at run time). They were measured with the GMT
tracker, this project's runs with TWIST2: the columns are shown side by side, not compared
cell by cell.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

FIGURES = Path(__file__).resolve().parent / "paper_figures.json"


@lru_cache(maxsize=1)
def figures() -> dict[str, Any]:
    return json.loads(FIGURES.read_text())


def note(table: str) -> str:
    """The paragraph a report prints above its table: where the 'paper' column comes from."""
    doc = figures()
    part = doc[table]
    setup = part.get("setup", doc["setup"])
    return (f"The 'paper ({doc['tracker']})' column gives {doc['citation']}'s published figures "
            f"({part['table']}; {setup.rstrip('.')}). {doc['note']}")


def _p(x: float) -> str:
    return f"{x:.1f} %"


def sequence_cell(table: str, row: str) -> str:
    """The paper's figures for one row of the long-horizon or ablation table, as one cell."""
    fig = figures()[table]["rows"].get(row)
    if fig is None:
        return "not in the paper"
    parts = []
    if "sr" in fig:
        parts.append(f"SR {_p(fig['sr'])}" + (f" ({fig['sr_count']})" if "sr_count" in fig else ""))
    lengths = fig.get("sr_by_length", {})
    if lengths:
        parts.append("SR L=" + "/".join(lengths) + ": " + "/".join(f"{v:.1f}" for v in lengths.values()) + " %")
    if "switch_sr" in fig:
        parts.append(f"switch {_p(fig['switch_sr'])}")
    if "fall_rate" in fig:
        parts.append(f"falls {_p(fig['fall_rate'])}")
    if "delta_q" in fig:
        parts.append(f"Δq {fig['delta_q']:.4f}")
    return "; ".join(parts)


def tracker_cell(tracker: str) -> str:
    for name, fig in figures()["trackers"]["rows"].items():
        if fig.get("ours") == tracker:
            return f"{name}: {fig['success']}"
    return "not in the paper"


def trackers_not_run(ours: list[str]) -> list[str]:
    """The paper's trackers with no counterpart here, with their published success."""
    return [f"{name} {fig['success']}" for name, fig in figures()["trackers"]["rows"].items()
            if fig.get("ours") not in ours]


def source_cell(source: str) -> str:
    fig = figures()["sources"]["rows"].get(source)
    if fig is None:
        return "not in the paper"
    return f"{fig['name']}: import {fig['import']}, execution {fig['execution']} = {fig['exec_sr']:.1f} %"
