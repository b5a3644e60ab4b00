"""The figures of ``skillmotion bench scale``, recorded per library size in ``bench/results/scale.json`` and
rendered as ``bench/results/scale.md`` (each run replaces its size's entry; the others stay)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from skillmotion_io.atomic import write_bytes_atomic

JSON, MARKDOWN = "scale.json", "scale.md"


def record_result(result: dict[str, Any], folder: Path) -> None:
    """Add (or replace) the figures of one size in ``folder``'s scale.json and rewrite scale.md from it."""
    path = folder / JSON
    doc: dict[str, Any] = json.loads(path.read_text()) if path.is_file() else {}
    sizes = doc.get("sizes", {})
    sizes[str(result["assets"])] = {**result, "measured": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    doc = {"command": "nice -n 10 skillmotion bench scale --assets N --json",
           "sizes": dict(sorted(sizes.items(), key=lambda kv: int(kv[0])))}
    write_bytes_atomic(path, (json.dumps(doc, indent=1) + "\n").encode())
    write_bytes_atomic(folder / MARKDOWN, render(doc).encode())


def render(doc: dict[str, Any]) -> str:
    """scale.md: one column per library size."""
    sizes = list(doc["sizes"].values())
    rows = [("assets", lambda r: f"{r['assets']:,}"),
            ("build (s)", lambda r: f"{r['build_s']:.0f}"),
            ("index bytes (MB; B an asset)", lambda r: f"{r['index_bytes'] / 1e6:.1f} ({r['index_bytes_per_asset']:.0f})"),
            ("open (ms)", lambda r: f"{r['open_ms']:.1f}"),
            ("ls --select walk (ms; rows)", lambda r: f"{r['ls_select_ms']:.0f} ({r['ls_select_rows']:,})"),
            ("add 1 asset (ms; CPU)", lambda r: f"{r['add_1_ms']:.0f} ({r['add_1_cpu_ms']:.0f})"),
            ("add 1,000 assets (ms)", lambda r: f"{r['add_1000_ms']:,.0f}"),
            ("compose 8 skills incl. open (ms; CPU)", lambda r: f"{r['compose_ms']:.0f} ({r['compose_cpu_ms']:.0f})"),
            ("  of which open / screen / compose (ms)",
             lambda r: "{open_ms:.0f} / {screen_ms:.0f} / {compose_ms:.0f}".format(**r["compose_parts_ms"])),
            ("  candidates ranked", lambda r: f"{r['compose_parts_ms']['candidates']:,.0f}"),
            ("again, same open library (ms; CPU)",
             lambda r: f"{r['compose_again_ms']:.0f} ({r['compose_again_cpu_ms']:.0f})"),
            ("peak RSS, reading process (MiB)", lambda r: f"{r['peak_rss_mib']:.0f}"),
            ("load average, start / end", lambda r: "{} / {}".format(*r["load_avg_1min"])),
            ("measured (UTC)", lambda r: r["measured"][:16].replace("T", " "))]
    lines = ["# Library scale", "",
             f"`{doc['command']}` on this machine (2 cores, shared with other work: the load average is given; "
             "wall times grow with it, CPU times much less). Libraries of N distinct assets varied from the real "
             "segmented clips; every figure is in `scale.json`.", "",
             "| | " + " | ".join(f"{r['assets']:,}" for r in sizes) + " |",
             "|---|" + "---:|" * len(sizes)]
    lines += [f"| {name} | " + " | ".join(_cell(cell, r) for r in sizes) + " |" for name, cell in rows[1:]]
    lines += ["", "Targets:", ""]
    lines += [f"- {r['assets']:,} assets, {k}: {v}" for r in sizes for k, v in r["targets"].items()]
    notes = [f"- {r['assets']:,} assets: {r['reads_note']}" for r in sizes if r.get("reads_note")]
    lines += ["", "Notes:", "", *notes] if notes else []
    return "\n".join(lines) + "\n"


def _cell(cell: Any, r: dict[str, Any]) -> str:
    try:
        return str(cell(r))
    except (KeyError, TypeError, ValueError):
        return "-"
