"""``skillmotion compose``: from an instruction and a library to one executable reference."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from composer.api import compose_labels
from composer.compose import METHODS
from composer.config import DEFAULT_CONFIG
from composer.library_source import SkillSource
from composer.planner import Vocabulary, make_planner, plan_from_labels
from composer.verify import load_verifier
from skillmotion_io.cli.common import EXIT_INVALID, EXIT_OK, add_json_flag, print_json
from skillmotion_io.codecs import write_asset
from skillmotion_io.errors import UsageError
from skillmotion_io.library.store import Library


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compose", help="compose skills from a library into one executable reference",
        description="Plan an instruction into skill labels (offline parser, or an LLM), resolve each to admitted "
                    "assets, choose splice points and transitions (CHOREO: state-conditioned entry over supported "
                    "frames, feasible exits, candidates ranked by the boundary mismatch d plus the execution evidence "
                    "recorded for --tracker, quintic seam when d < delta, else a standing bridge) and write the "
                    "composed reference as a SkillMotion asset with its segment table. CHOREO never refuses a plan "
                    "that plain concatenation composes: when no transition passes validation it uses the "
                    "least-violating one and records a warning in the boundary.",
        epilog='Example: skillmotion compose "walk, then squat, then wave twice" -L demo_out/library '
               "-o seq.skm.zip --run --rrd seq.rrd")
    p.add_argument("instruction", nargs="?", default=None, help="what to do, e.g. 'walk forward, then squat'")
    p.add_argument("--library", "-L", type=Path, required=True, metavar="LIB")
    p.add_argument("--output", "-o", type=Path, help="write the composed asset here (.skm.zip, .skm.zarr, .mcap, "
                   "or a library: added to it)")
    p.add_argument("--plan", help="comma-separated skill labels instead of an instruction")
    p.add_argument("--method", choices=METHODS, default="choreo", help="transition method (default choreo)")
    p.add_argument("--planner", choices=("offline", "llm"), default="offline",
                   help="offline: deterministic parser (default); llm: an OpenAI-compatible endpoint "
                        "(SKILLMOTION_LLM_BASE_URL, SKILLMOTION_LLM_MODEL, SKILLMOTION_LLM_API_KEY)")
    p.add_argument("--delta", type=float, default=DEFAULT_CONFIG.delta, help="d threshold: seam below, bridge at "
                   f"or above (default {DEFAULT_CONFIG.delta})")
    p.add_argument("--no-continuity", action="store_true", help="ablation: weighted costs do not rank candidates")
    p.add_argument("--no-compatibility", action="store_true",
                   help="ablation: the default static entry instead of state-conditioned entry matching")
    p.add_argument("--no-bridge-validation", action="store_true", help="ablation: do not validate seams and bridges")
    p.add_argument("--run", action="store_true", help="execute the result with the runner (skillmotion run)")
    p.add_argument("--tracker", default="twist2", help="the tracker whose execution evidence ranks candidates, and "
                   "that --run and --verify use (default twist2)")
    p.add_argument("--verify", type=int, default=0, metavar="N",
                   help="CHOREO: execute up to N candidate transitions per boundary briefly in MuJoCo (the "
                        "predecessor's last second, the transition, the successor's first second) where the best "
                        "has no evidence for the tracker or the runner-up is close, and keep the first that survives "
                        "(default 0: off; costs about 0.1-0.3 s per candidate)")
    p.add_argument("--rrd", type=Path, help="Rerun recording of the --run execution")
    p.add_argument("--mcap", type=Path, help="MCAP log of the --run execution")
    add_json_flag(p)
    p.set_defaults(func=run)


def _print(plan: Any, composed: Any, out: Path | None, written: Any) -> None:
    print("plan: " + " -> ".join(f"{s.label}" + (f" ({s.match} '{s.phrase}')" if s.match not in ("exact", "given")
                                               else "") for s in plan.steps))
    for w in plan.warnings:
        print(f"  note: {w}")
    comp = composed.asset.semantic.provenance.composition
    for b in comp.boundaries:
        print(f"  boundary {b.index}: {b.from_asset} @ {b.exit_frame} -> {b.to_asset} @ {b.entry_frame}: "
              f"d = {b.d:.2f} -> {b.decision}" + (f" ({b.seam_s:.2f} s)" if b.seam_s else "")
              + (f", {len(b.rejected)} candidates rejected" if b.rejected else "")
              + (f"; verified {b.verification['tried']} in {b.verification['wall_s']:.2f} s" if b.verification
                 else ""))
        for w in b.warnings:
            print(f"    warning: {w}")
    m = composed.metrics
    print(f"composed: {m['frames']} frames, {m['duration_s']:.1f} s; seam dq mean {m['dq_seam_mean']:.3f} rad, "
          f"max {m['dq_seam_max']:.3f} rad (clip frames p99 {m['dq_clip_p99']:.3f})")
    if out and written.status == "pending":
        print(f"wrote {out}")
    elif out:
        adm = written.execution.admission
        print(f"wrote {written.id} into {out}: {written.status}"
              + (f" ({'; '.join(adm.reasons)})" if adm.reasons else "")
              + (f"; run it with: skillmotion run {out} --select '{written.id}'" if written.status != "quarantined"
                 else ""))


def run(args: argparse.Namespace) -> int:
    if not args.plan and not (args.instruction or "").strip():
        raise UsageError("give an instruction or --plan label1,label2,...")
    cfg = replace(DEFAULT_CONFIG, delta=args.delta, continuity=not args.no_continuity,
                  compatibility=not args.no_compatibility, bridge_validation=not args.no_bridge_validation,
                  tracker=args.tracker, verify=replace(DEFAULT_CONFIG.verify, candidates=max(args.verify, 0)))
    verifier = load_verifier() if args.verify > 0 else None
    with Library(args.library) as lib:
        vocab_source = SkillSource.from_library(lib, set())
        vocabulary = Vocabulary.from_entries(vocab_source.entries)
        plan = (plan_from_labels([x.strip() for x in args.plan.split(",")], vocabulary) if args.plan
                else make_planner(args.planner).plan(args.instruction, vocabulary))
        source = SkillSource.from_library(lib, set(plan.labels))
    composed = compose_labels(plan.labels, source, method=args.method, config=cfg, instruction=args.instruction,
                              verifier=verifier)
    written = _write(composed.asset, args.output) if args.output else composed.asset
    if args.json:
        print_json({"plan": plan.to_dict(), "asset": composed.asset.id, "output": str(args.output) if args.output
                    else None, "status": written.status,
                    "composition": composed.asset.semantic.provenance.composition.to_dict(),
                    "metrics": composed.metrics})
    else:
        _print(plan, composed, args.output, written)
    if args.run:
        return _run(args, composed.asset)
    return EXIT_INVALID if written.status == "quarantined" else EXIT_OK


def _write(asset: Any, out: Path) -> Any:
    """Write the composed asset; into a library it goes through the admission gate first.

    An admitted composed reference is one ``skillmotion run LIB`` runs like any other asset; the
    asset as written (with its admission) is returned.
    """
    from skillmotion_io.admission import admit_composed
    from skillmotion_io.library.store import is_library

    if is_library(out) or out.suffix == ".skm-lib":
        asset = admit_composed(asset)
        with Library(out, mode="a") as lib:
            lib.add(asset, replace=True)
    else:
        write_asset(asset, out)
    return asset


def _run(args: argparse.Namespace, asset: Any) -> int:
    """Hand the composed reference to ``skillmotion run`` (the runner's own command, at the CLI's edge)."""
    import tempfile

    from skillmotion_io.cli.main import main as skillmotion
    from skillmotion_io.library.store import is_library

    with tempfile.TemporaryDirectory() as tmp:
        if args.output and (is_library(args.output) or args.output.suffix == ".skm-lib"):
            argv = ["run", asset.id, "--library", str(args.output)]  # by id, as written there
        else:
            path = args.output if args.output else Path(tmp) / "composed.skm.zip"
            if path != args.output:
                write_asset(asset, path)
            argv = ["run", str(path)]
        argv += ["--tracker", args.tracker]
        for flag, value in (("--rrd", args.rrd), ("--mcap", args.mcap)):
            if value:
                argv += [flag, str(value)]
        if args.json:
            argv.append("--json")
        sys.stdout.flush()
        return skillmotion(argv)
