"""``skillmotion compose``: from an instruction and a library to one executable reference.

The parser, the composition step and its output live here; the command that users run
is registered by the application layer (``skillmotion.compose_cmd``), which adds
``--run`` (executing the result needs the runner, which the composer never imports).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

from skillmotion_composer.api import ComposeOutcome, plan_and_compose
from skillmotion_composer.compose import METHODS
from skillmotion_composer.config import DEFAULT_CONFIG, ComposerConfig, RoutingConfig
from skillmotion_composer.transition_verifier import load_verifier
from skillmotion_io.cli import args as args_
from skillmotion_io.cli.common import EXIT_INVALID, EXIT_OK, add_json_flag, print_json
from skillmotion_io.core.errors import UsageError


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``compose`` with every composition option; returns its parser (for a caller to extend)."""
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
    p.add_argument("--delta", type=args_.THRESHOLD, default=DEFAULT_CONFIG.delta, help="d threshold: seam below, bridge at "
                   f"or above (default {DEFAULT_CONFIG.delta})")
    p.add_argument("--no-continuity", action="store_true", help="ablation: weighted costs do not rank candidates")
    p.add_argument("--no-compatibility", action="store_true",
                   help="ablation: the default static entry instead of state-conditioned entry matching")
    p.add_argument("--no-bridge-validation", action="store_true", help="ablation: do not validate seams and bridges")
    p.add_argument("--tracker", default="twist2", help="the tracker whose execution evidence ranks candidates, and "
                   "that --run and --verify use (default twist2)")
    p.add_argument("--trackers", metavar="NAME[,NAME...]",
                   help="route each skill to its best-evidenced tracker among these (the CHOREO paper's k_i; e.g. "
                        "twist2,holosoma-wbt-ppo,holosoma-loco): candidates are ranked by their own tracker's "
                        "evidence, ties go to the earlier name, and each segment of the result names its tracker "
                        "(transitions the incoming skill's). Default: --tracker alone for the whole sequence")
    p.add_argument("--verify", type=args_.COUNT_OR_ZERO, default=0, metavar="N",
                   help="CHOREO: execute up to N candidate transitions per boundary briefly in MuJoCo (the "
                        "predecessor's last second, the transition, the successor's first second) where the best "
                        "has no evidence for the tracker or the runner-up is close, and keep the first that survives "
                        "(default 0: off; costs about 0.1-0.3 s per candidate)")
    add_json_flag(p)
    p.set_defaults(func=run)
    return p


def tracker_names(text: str | None) -> tuple[str, ...]:
    """``--trackers a,b,c`` as names in order, each once; empty for none."""
    if text is None:
        return ()
    names = [n.strip() for n in text.split(",")]
    if not all(names):
        raise UsageError(f"--trackers {text!r}: an empty tracker name (give NAME[,NAME...])", field="trackers")
    return tuple(dict.fromkeys(names))


def config_from_args(args: argparse.Namespace) -> ComposerConfig:
    trackers = tracker_names(getattr(args, "trackers", None))
    cfg = replace(DEFAULT_CONFIG, delta=args.delta, continuity=not args.no_continuity,
                   compatibility=not args.no_compatibility, bridge_validation=not args.no_bridge_validation,
                   tracker=trackers[0] if trackers else args.tracker, routing=RoutingConfig(trackers=trackers),
                   verify=replace(DEFAULT_CONFIG.verify, candidates=max(args.verify, 0)),
                   conditions=getattr(args, "conditions", DEFAULT_CONFIG.conditions))
    draws = getattr(args, "verify_draws", 0) or 0
    return replace(cfg, verify=replace(cfg.verify, draws=draws)) if draws else cfg


def compose_from_args(args: argparse.Namespace) -> ComposeOutcome:
    """Plan, compose and (with ``--output``) write, as the parsed ``compose`` options say."""
    if not args.plan and not (args.instruction or "").strip():
        raise UsageError("give an instruction or --plan label1,label2,...")
    return plan_and_compose(args.library, instruction=args.instruction,
                            labels=[x.strip() for x in args.plan.split(",")] if args.plan else None,
                            planner=args.planner, method=args.method, config=config_from_args(args),
                            verifier=load_verifier() if args.verify > 0 or getattr(args, "verify_draws", 0) else None,
                            output=args.output)


def outcome_dict(outcome: ComposeOutcome) -> dict[str, Any]:
    """The ``--json`` document of a composition."""
    composed = outcome.composed
    comp = composed.asset.semantic.provenance.composition
    assert comp is not None  # a composed asset always carries its composition
    return {"plan": outcome.plan.to_dict(), "notes": list(outcome.notes), "asset": composed.asset.id,
            "output": str(outcome.output) if outcome.output else None, "status": outcome.written.status,
            "composition": comp.to_dict(), "metrics": composed.metrics}


def print_outcome(outcome: ComposeOutcome) -> None:
    """The readable summary of a composition: plan, boundaries, metrics, where it was written."""
    for note in outcome.notes:
        print(f"note: {note}")
    _print(outcome.plan, outcome.composed, outcome.output, outcome.written)


def exit_code(outcome: ComposeOutcome) -> int:
    return EXIT_INVALID if outcome.written.status == "quarantined" else EXIT_OK


def _print(plan: Any, composed: Any, out: Path | None, written: Any) -> None:
    print("plan: " + " -> ".join(f"{s.label}" + (f" ({s.match} '{s.phrase}')" if s.match not in ("exact", "given")
                                               else "") for s in plan.steps))
    for w in plan.warnings:
        print(f"  note: {w}")
    comp = composed.asset.semantic.provenance.composition
    routed = [f"{s.asset_id}: {s.tracker}" for s in comp.segments if s.kind == "skill" and s.tracker]
    if routed:
        print("trackers: " + ", ".join(routed))
    for b in comp.boundaries:
        print(f"  boundary {b.index}: {b.from_asset} @ {b.exit_frame} -> {b.to_asset} @ {b.entry_frame}: "
              f"d = {b.d:.2f} -> {b.decision}" + (f" ({b.seam_s:.2f} s)" if b.seam_s else "")
              + (f", half-life {b.half_life_s:.2f} s" if b.half_life_s else "")
              + (f", risk {100 * b.risk:.2f} % ({b.risk_source})" if b.risk is not None else "")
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
    outcome = compose_from_args(args)
    if args.json:
        print_json(outcome_dict(outcome))
    else:
        print_outcome(outcome)
    return exit_code(outcome)
