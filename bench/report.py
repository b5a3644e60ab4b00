"""Markdown reports and PNG plots for ``skillmotion bench``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from skillmotion_bench import paper


def _pct(r: dict | None) -> str:
    if not r or r.get("rate") is None:
        return "-"
    lo, hi = r["ci95"]
    return f"{100 * r['rate']:.1f} % [{100 * lo:.0f}, {100 * hi:.0f}] ({r['k']}/{r['n']})"


def _num(x: float | None, fmt: str = ".3f") -> str:
    return "-" if x is None else format(x, fmt)


def long_horizon_markdown(title: str, summary: dict, meta: dict[str, Any], lengths: list[int],
                          paper_table: str | None = "long_horizon",
                          extra: tuple[str, dict[str, str]] | None = None) -> str:
    """``extra``: an optional further column, (header, cell per row), e.g. the broken bounds."""
    lines = [f"# {title}", "", f"Command: `{meta['command']}`  ", f"Commit: `{meta['commit']}`  ",
             f"Tracker: {meta['tracker']}, seed {meta['seed']}; tasks: {meta['tasks']} "
             f"({meta['boundaries']} planned boundaries); library: {meta['library_assets']} admitted assets  ",
             f"Wall time of this invocation: {meta['wall_s']:.0f} s on {meta['workers']} worker(s) ({meta['machine']}); "
             f"episodes' own wall time summed: {meta.get('episodes_wall_s', 0):.0f} s (episodes recorded by an "
             "earlier, interrupted or partial invocation are not run again)", "",
             paper.note(paper_table) if paper_table else "The CHOREO paper has no counterpart of this table.", "",
             "Rates with 95 % Wilson intervals; every episode is in the denominator.", ""]
    header = "| method | " + " | ".join(f"SR L={L}" for L in lengths) + " | SR all | switch SR | fall rate | " \
             "Δq (rad) | latency (s) | hazard per boundary | " \
             + (f"{extra[0]} | " if extra else "") + ("paper (GMT) |" if paper_table else "")
    lines += [header, "|" + "---|" * (header.count("|") - 1)]
    for name, row in summary["table"].items():
        cells = [_pct(row["sr_by_length"].get(str(L))) for L in lengths]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {_pct(row['sr'])} | {_pct(row['switch_sr'])} | "
                     f"{_pct(row['fall_rate'])} | {_num(row['delta_q'])} | {_num(row['latency_s'], '.2f')} | "
                     f"{_pct(row['hazard'])} | "
                     + (f"{extra[1].get(name, '-')} | " if extra else "")
                     + (f"{paper.sequence_cell(paper_table, name)} |" if paper_table else ""))
    lines += ["", "Failures that were not falls: "
              + ", ".join(f"{n}: {row['composition_failures']} composition, {row['runtime_failures']} runtime"
                          for n, row in summary["table"].items()), ""]
    if summary["paired"]:
        lines += ["Paired comparisons on the same tasks (sequences only the reference method completed vs only "
                  "the other; two-sided exact sign test):", "", "| method | vs | ref only | other only | p |",
                  "|---|---|---|---|---|"]
        for name, p in summary["paired"].items():
            lines.append(f"| {name} | {p['against']} | {p['ref_only']} | {p['other_only']} | {p['sign_test_p']:.3g} |")
    lines.append("")
    return "\n".join(lines)


def plots(summary: dict, lengths: list[int], out: Path, stem: str) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, row in summary["table"].items():
        ys = [row["sr_by_length"].get(str(L), {}).get("rate") for L in lengths]
        ax.plot(lengths, [y if y is not None else float("nan") for y in ys], marker="o", label=name)
    ax.set_xlabel("sequence length (skills)")
    ax.set_ylabel("sequence success rate")
    ax.set_ylim(0, 1.05)
    ax.set_xticks(lengths)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / f"{stem}_success_by_length.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    names = list(summary["table"])
    rates = [summary["table"][n]["fall_rate"]["rate"] or 0.0 for n in names]
    errs = [[r - summary["table"][n]["fall_rate"]["ci95"][0] for n, r in zip(names, rates)],
            [summary["table"][n]["fall_rate"]["ci95"][1] - r for n, r in zip(names, rates)]]
    ax.bar(names, rates, yerr=errs, capsize=4, color="#c0504d")
    ax.set_ylabel("fall rate (95 % CI)")
    ax.set_ylim(0, 1)
    ax.tick_params(axis="x", labelsize=8, rotation=15)
    fig.tight_layout()
    paths.append(out / f"{stem}_fall_rate.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
