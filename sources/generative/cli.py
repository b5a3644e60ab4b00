"""``skillmotion generate``: sample a generative model into an admitted SkillMotion library."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from skillmotion_io.cli import args as args_
from skillmotion_io.cli.common import EXIT_OK, print_json
from skillmotion_sources.cli_options import add_ingest_options, finish_command

DEFAULT_PER_LABEL = 5  # 12 labels x 5 = 60 motions: enough to see what the gate makes of the model


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "generate", help="sample a generative motion model into a SkillMotion library",
        description="Sample the label-conditioned motion diffusion model (default: the built-in one in "
                    "sources/generative/models, ONNX + numpy DDIM) for each label and store every motion as a "
                    "30 Hz asset (id generative/MODEL/LABEL/seedS-III, source kind generative; provenance "
                    "names the ONNX file, its SHA-256, the model card, the seed, guidance and steps). Every "
                    "asset is levelled onto the floor, contacts are inferred, and it goes through the "
                    "library's admission gate with motion checks: joints slightly beyond the limits are "
                    "repaired, anything worse, and ground penetration, quarantines it.",
        epilog="Exit codes: 0 every label generated (some motions may be quarantined), 1 a label failed, "
               "2 usage error. Ids are deterministic: a rerun with the same seed replaces the assets.")
    p.add_argument("-o", "--output", "--library", dest="library", type=Path, required=True, metavar="LIBRARY")
    p.add_argument("--model", type=Path, metavar="DIR", help="a model directory or card (default: built in)")
    p.add_argument("--labels", help="comma-separated labels (default: every label the model knows)")
    p.add_argument("--per-label", type=args_.COUNT, default=DEFAULT_PER_LABEL,
                   help=f"motions per label (default {DEFAULT_PER_LABEL})")
    p.add_argument("--seed", type=args_.SEED, default=0, help="sampling seed (default 0)")
    p.add_argument("--guidance", type=args_.FINITE, help="classifier-free guidance scale (default: the card's)")
    p.add_argument("--steps", type=args_.COUNT, help="DDIM steps (default: the card's)")
    p.add_argument("--limit", type=args_.COUNT, metavar="N", help="keep only the first N motions (e.g. to track-check a few)")
    p.add_argument("--list-labels", action="store_true", help="print the model's labels and card and exit")
    add_ingest_options(p, report_name="generate_report.json", workers_help="worker processes for admission (default 1)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:

    from skillmotion_io.core.errors import UsageError
    from skillmotion_sources.generative.convert import convert_generated
    from skillmotion_sources.generative.diffusion import load_diffusion

    gen = load_diffusion(args.model, guidance=args.guidance, steps=args.steps)
    if args.list_labels:
        card = gen.card
        doc = {"id": card["id"], "labels": list(gen.labels), "window": card["window"], "sampler": card["sampler"],
               "parameters": card["model"]["parameters"], "training": {k: card["training"][k] for k in
                                                                      ("command", "seed", "final_loss")}}
        if args.json:
            print_json(doc)
        else:
            print(f"{doc['id']}: {doc['parameters']} parameters, trained by {doc['training']['command']}")
            print("labels: " + ", ".join(doc["labels"]))
        return EXIT_OK
    if args.per_label < 1:
        raise UsageError("--per-label must be at least 1", field="per_label")
    labels = [x.strip() for x in args.labels.split(",") if x.strip()] if args.labels else None
    for label in labels or ():
        gen.label_index(label)  # an unknown label is a usage error before any work
    total = len(labels or gen.labels) * args.per_label
    total = min(total, args.limit) if args.limit is not None else total
    return finish_command(
        lambda on_done: convert_generated(args.library, per_label=args.per_label, seed=args.seed,
                                          trackability=args.check_tracking, workers=args.workers, generator=gen,
                                          labels=labels, limit=args.limit, on_done=on_done),
        total, args, desc="admitting", unit="motion", summary=print_summary)


def print_summary(doc: dict[str, Any]) -> None:
    """Per label what the gate decided, then why: reasons (quarantine) and warnings (kept) by kind."""
    g = doc["generator"]
    print(f"{g['name']} ({g.get('model_card', '?')}), seed {g['seed']}, guidance {g.get('guidance')}, "
          f"{g.get('steps')} DDIM steps")
    print(f"{'label':24} {'admitted':>9} {'repaired':>9} {'quarantined':>12}")
    for label, c in doc["by_label"].items():
        print(f"{label[:24]:24} {c.get('admitted', 0):9d} {c.get('repaired', 0):9d} {c.get('quarantined', 0):12d}")
    print(f"\n{doc['motions']} motions into {doc['library']} in {doc['seconds']:.1f} s: {doc['admitted']} admitted, "
          f"{doc['repaired']} repaired, {doc['quarantined']} quarantined, {doc['failed']} labels failed")
    if doc["reasons"]:
        print("quarantined for: " + "; ".join(f"{k} x{v}" for k, v in
                                              sorted(doc["reasons"].items(), key=lambda kv: -kv[1])))
    if doc["repairs"]:
        print("repaired by: " + "; ".join(f"{k} x{v}" for k, v in sorted(doc["repairs"].items())))
    if doc["warnings"]:
        from skillmotion_io.core.codes import CODES

        print("warnings (kept): " + "; ".join(f"{k} {CODES[k].title} x{v}" for k, v in
                                              sorted(doc["warnings"].items(), key=lambda kv: -kv[1])))
    for f in doc["failures"]:
        print(f"  failed {f['label']}: {f['error']}")
    for a in doc["assets"]:
        if "tracking" in a:
            t = a["tracking"]
            print(f"  tracking {a['id']}: {t['result']} (fall {t.get('fall_time')}, {t.get('fall_cause')}, "
                  f"joint error {t.get('mean_joint_error')})")
    for a in doc["assets"]:
        if a["status"] == "quarantined":
            print(f"  quarantined {a['id']}: {'; '.join(a['reasons'])[:240]}")
