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
             f"{meta.get('episodes', 0)} episodes, {meta.get('episodes_sim_s', 0):.0f} s of simulated time in all "
             "(episodes recorded by an earlier, interrupted or partial invocation are not run again; an episode's "
             "own wall time is not given: a batch's episodes are in flight together)", "",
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
        lines += ["Paired comparisons on the same tasks (tasks whose success fraction over the seeds is higher "
                  "for the reference method vs for the other; two-sided exact sign test, and the exact Wilcoxon "
                  "signed-rank test on the per-task fractions):", "",
                  "| method | vs | ref better | other better | sign test p | Wilcoxon p |", "|---|---|---|---|---|---|"]
        for name, p in summary["paired"].items():
            w = p.get("wilcoxon_p")
            lines.append(f"| {name} | {p['against']} | {p['ref_only']} | {p['other_only']} | {p['sign_test_p']:.3g} | "
                         f"{'-' if w is None else format(w, '.3g')} |")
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


def _mean_max(cell: dict | None, fmt: str = ".2f") -> str:
    return "-" if not cell else f"{format(cell['mean'], fmt)} / {format(cell['max'], fmt)}"


def v2_markdown(summary: dict, lengths: list[int], meta: dict[str, Any]) -> str:
    """The v2 protocol's sections: progress and safety, hazard-predicted success, further trackers."""
    from skillmotion_runner.perturb import perturbation_profile

    profile = perturbation_profile(meta.get("perturb", "nominal"))
    seeds = meta.get("seeds") or [meta.get("seed", 0)]
    lines = ["", "## Protocol", "",
             f"Perturbation: {profile.name} ({profile.description}); {len(seeds)} trial seed(s) "
             f"({', '.join(map(str, seeds))}) per (task, method, tracker), initial joint noise "
             f"{meta.get('joint_noise_rad', 0.0):g} rad; every method of a task meets the same draws.", "",
             "## Progress and hardware safety at the boundaries", "",
             "Progress: the fraction of a plan's skills completed, per episode, averaged. Safety over each attempted "
             "boundary's transition and the first 5 control steps of the skill after it (mean / max over "
             "boundaries): peak joint speed as a fraction of its velocity limit, time with a motor at its torque "
             "limit, peak torque, foot slip (a foot in contact, m/s).", "",
             "| method | progress | peak joint speed / limit | boundaries with saturation | saturation (s) | "
             "peak torque (N m) | foot slip (m/s) |", "|---|---|---|---|---|---|---|"]
    for name, row in summary["table"].items():
        s = row.get("safety") or {}
        prog = row.get("progress")
        lines.append(f"| {name} | {'-' if prog is None else f'{100 * prog:.1f} %'} | "
                     f"{_mean_max(s.get('peak_speed_frac'))} | {_pct(s.get('saturated_boundaries'))} | "
                     f"{_mean_max(s.get('saturation_s'), '.3f')} | {_mean_max(s.get('peak_torque'), '.1f')} | "
                     f"{_mean_max(s.get('foot_slip'))} |")
    lines += ["", "## Hazard-predicted success", "",
              "h: the fraction of attempted boundaries the robot did not get through (pooled over lengths); if "
              "boundary failures were independent and the only ones, a plan of L skills would succeed with "
              "(1 - h)^(L - 1). h_s: the fraction of attempted skills it fell in with no boundary to blame (past "
              "the entry window); with both, (1 - h)^(L - 1) (1 - h_s)^L. Per length: measured / predicted by h "
              "[the band h's 95 % interval gives] / predicted by h and h_s:", "",
              "| method | h | h_s | " + " | ".join(f"L={L} measured / predicted" for L in lengths) + " |",
              "|---|---|---|" + "---|" * len(lengths)]
    for name, row in summary["table"].items():
        hp = row.get("hazard_prediction") or {}
        cells = []
        for L in lengths:
            c = hp.get("by_length", {}).get(str(L))
            if not c or c["predicted"] is None:
                cells.append("-")
                continue
            lo, hi = c["predicted_ci95"]
            both = c.get("predicted_with_skills")
            cells.append(f"{100 * c['measured']['rate']:.1f} % / {100 * c['predicted']:.1f} % "
                         f"[{100 * lo:.0f}, {100 * hi:.0f}] / " + ("-" if both is None else f"{100 * both:.1f} %"))
        lines.append(f"| {name} | {_pct(hp.get('boundary_failure'))} | {_pct(hp.get('skill_failure'))} | "
                     + " | ".join(cells) + " |")
    lines += kinds_markdown(summary)
    for tracker, other in summary.get("trackers", {}).items():
        lines += ["", f"## Tracker {tracker} (same tasks, seeds and perturbation)", "",
                  "| method | SR all | switch SR | fall rate | progress | boundary failure h |", "|---|---|---|---|---|---|"]
        for name, row in other["table"].items():
            prog = row.get("progress")
            lines.append(f"| {name} | {_pct(row['sr'])} | {_pct(row['switch_sr'])} | {_pct(row['fall_rate'])} | "
                         f"{'-' if prog is None else f'{100 * prog:.1f} %'} | "
                         f"{_pct(row['hazard_prediction']['boundary_failure'])} |")
    lines.append("")
    return "\n".join(lines)


def kinds_markdown(summary: dict) -> list[str]:
    """Per method: each transition kind's share of the attempted boundaries and its boundary hazard, and the
    composition time per boundary."""
    lines = ["", "## Transition kinds", "",
             "Per method, each kind of transition chosen: its share of the attempted boundaries and its boundary "
             "hazard (falls attributed to the boundary, over boundaries of that kind attempted); composition "
             "time per planned boundary (mean over episodes that time it, ms).", "",
             "| method | kind | share of attempted boundaries | boundary hazard | compose ms per boundary |",
             "|---|---|---|---|---|"]
    for name, row in summary["table"].items():
        ms = row.get("compose_ms_per_boundary")
        for kind, cell in (row.get("by_kind") or {}).items():
            lines.append(f"| {name} | {kind} | {_pct(cell['share'])} | {_pct(cell['hazard'])} | "
                         f"{'-' if ms is None else f'{ms:.0f}'} |")
    return lines
