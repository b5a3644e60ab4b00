"""``skillmotion compose --plans FILE``: several plans composed from one open library, one document out.

Opening a library and screening a label's assets cost more than a composition does at a
few thousand assets; composing plans one command at a time pays them again each time.
Here the library is opened once and served by one
:class:`~skillmotion_composer.library_source.LibrarySkills`, so each label is screened once
for all the plans that use it. FILE is JSON, a list (or ``{"plans": [...]}``) whose items
are an instruction, or an object with ``instruction`` or ``plan`` (labels, a list or
comma-separated) and an optional ``name``; any other file holds one instruction a line
(blank lines and lines starting with ``#`` skipped). A plan that cannot be composed is
reported in its place and the others still run.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import orjson

from skillmotion_io.cli.common import EXIT_INVALID, EXIT_OK, no_input, print_json
from skillmotion_io.core.errors import SkillMotionError, UsageError


@dataclass(frozen=True)
class PlanRequest:
    """One plan of the file: an instruction or labels, and the name it is reported under."""

    name: str
    instruction: str | None = None
    labels: tuple[str, ...] | None = None


def read_plans(path: Path) -> list[PlanRequest]:
    """The plans of ``path`` (module docstring); a malformed file is a usage error naming the item."""
    if not path.is_file():
        raise no_input(path)
    text = path.read_text(encoding="utf-8")
    if path.suffix != ".json" and not text.lstrip().startswith(("[", "{")):
        lines = [x for x in (s.strip() for s in text.splitlines()) if x and not x.startswith("#")]
        if not lines:
            raise UsageError(f"--plans: {path} holds no plans", field="plans")
        return [PlanRequest(name=str(i), instruction=s) for i, s in enumerate(lines)]
    try:
        doc = orjson.loads(text)
    except orjson.JSONDecodeError as exc:
        raise UsageError(f"--plans: {path} is not JSON ({exc})", field="plans") from None
    items = doc.get("plans") if isinstance(doc, dict) else doc
    if not isinstance(items, list) or not items:
        raise UsageError(f"--plans: {path} holds no list of plans", field="plans")
    return [_request(i, item) for i, item in enumerate(items)]


def _request(i: int, item: Any) -> PlanRequest:
    if isinstance(item, str) and item.strip():
        return PlanRequest(name=str(i), instruction=item)
    if isinstance(item, dict):
        name, instruction, labels = str(item.get("name", i)), item.get("instruction"), item.get("plan")
        if isinstance(labels, str):
            labels = [x.strip() for x in labels.split(",") if x.strip()]
        if (instruction is None) == (labels is None):
            raise UsageError(f"--plans: plan {i} needs an instruction or a plan, not both or neither",
                             field=f"plans[{i}]")
        if labels is not None and (not isinstance(labels, list) or not labels
                                   or not all(isinstance(x, str) for x in labels)):
            raise UsageError(f"--plans: plan {i}: 'plan' must list skill labels", field=f"plans[{i}].plan")
        if instruction is not None and not (isinstance(instruction, str) and instruction.strip()):
            raise UsageError(f"--plans: plan {i}: 'instruction' must be text", field=f"plans[{i}].instruction")
        return PlanRequest(name=name, instruction=instruction, labels=tuple(labels) if labels else None)
    raise UsageError(f"--plans: plan {i} is neither an instruction nor an object", field=f"plans[{i}]")


def check_arguments(args: argparse.Namespace) -> None:
    """``--plans`` stands for the instruction and ``--plan``; its compositions go into a library or nowhere."""
    from skillmotion_io.library.store import LIBRARY_SUFFIX, is_library

    if args.plan or (args.instruction or "").strip():
        raise UsageError("give --plans FILE, or an instruction or --plan, not both", field="plans")
    for option, given in (("--run", args.run), ("--rrd", args.rrd), ("--mcap", args.mcap)):
        if given:
            raise UsageError(f"{option} executes one composition: not with --plans", field="plans")
    out = args.output
    if out is not None and not (is_library(out) or out.name.endswith(LIBRARY_SUFFIX)):
        raise UsageError("--plans writes its compositions into a library (-o LIB.skm-lib), not one file",
                         field="output")


def compose_plans(args: argparse.Namespace) -> dict[str, Any]:
    """Every plan of ``args.plans`` composed from ``args.library`` opened once: the document ``--json`` prints."""
    from skillmotion_composer import cli as composer_cli
    from skillmotion_composer.api import plan_and_compose
    from skillmotion_composer.library_source import LibrarySkills
    from skillmotion_composer.transition_verifier import load_verifier
    from skillmotion_io.library.store import Library

    requests = read_plans(args.plans)
    config = composer_cli.config_from_args(args)
    verifier = load_verifier() if args.verify > 0 or getattr(args, "verify_draws", 0) else None
    results: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    with Library(args.library) as lib:
        skills = LibrarySkills(lib, stand_label=config.bridge.stand_label)
        open_ms = (time.perf_counter() - t0) * 1e3
        for req in requests:
            t = time.perf_counter()
            try:
                outcome = plan_and_compose(skills, instruction=req.instruction, labels=req.labels,
                                           planner=args.planner, method=args.method, config=config,
                                           verifier=verifier, output=args.output)
            except SkillMotionError as exc:
                results.append({"name": req.name, "ok": False, "ms": _ms(t),
                                "error": {"code": exc.code, "message": exc.message, "field": exc.field}})
                continue
            results.append({"name": req.name, "ok": outcome.written.status != "quarantined", "ms": _ms(t),
                            **composer_cli.outcome_dict(outcome), "outcome": outcome})
    return {"library": str(args.library), "plans": len(requests), "composed": sum(r["ok"] for r in results),
            "failed": sum(not r["ok"] for r in results), "open_ms": round(open_ms, 1), "total_ms": _ms(t0),
            "results": results}


def _ms(since: float) -> float:
    return round((time.perf_counter() - since) * 1e3, 1)


def run(args: argparse.Namespace) -> int:
    """``compose --plans`` (its arguments checked: :func:`check_arguments`): one JSON document with ``--json``,
    else each plan's summary in turn."""
    from skillmotion_composer import cli as composer_cli

    doc = compose_plans(args)
    if args.json:
        print_json({**doc, "results": [{k: v for k, v in r.items() if k != "outcome"} for r in doc["results"]]})
    else:
        for r in doc["results"]:
            print(f"[{r['name']}] " + (f"error: {r['error']['code']} {r['error']['message']}" if "error" in r
                                       else f"{r['ms']:.0f} ms"))
            if "outcome" in r:
                composer_cli.print_outcome(r["outcome"])
        print(f"{doc['composed']} of {doc['plans']} plans composed from {doc['library']} (opened once, "
              f"{doc['total_ms'] / 1e3:.2f} s in all)")
    return EXIT_OK if not doc["failed"] else EXIT_INVALID
