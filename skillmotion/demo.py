"""``skillmotion demo``: the quick start's main job on an embedded default.

Converts a few real clips (``../shared/motions`` when present, otherwise generated
clips), writes each as Zarr and MCAP and into a library, validates everything,
prints the summaries, then composes them into one sequence and executes it on the
simulated G1 with a pretrained tracker, writing a Rerun recording and an MCAP log.
The last two stages are the pipeline's :func:`~skillmotion.pipeline.compose_into` and
:func:`~skillmotion.pipeline.run_reference`, shown as the ``compose`` and ``run``
commands show them.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from skillmotion.pipeline import compose_into, run_reference
from skillmotion_composer.cli import exit_code, outcome_dict, print_outcome
from skillmotion_io.cli import args as args_
from skillmotion_io.cli.common import EXIT_INVALID, EXIT_OK, print_json
from skillmotion_io.cli.info_cmd import asset_summary, library_summary, print_asset, print_library
from skillmotion_io.codecs import write_asset
from skillmotion_io.core.errors import ConversionError
from skillmotion_io.ingest.admission import admit
from skillmotion_io.ingest.convert_job import SourceFile, convert_file, licence_for
from skillmotion_io.library.store import Library
from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.motion.synthetic import SKILLS, generated_clip
from skillmotion_io.validation.validator import validate_path
from skillmotion_runner.cli import print_single
from skillmotion_viewer.catalogue.build import CatalogueSummary

# one clip from each of four datasets, in four formats (unitree-csv, kimodo-csv, gmr-pkl, phc-pkl)
DEMO_CLIPS = (
    "g1_moves/dance/J_Dance2_Salsa/retarget/J_Dance2_Salsa.csv",
    "protomotions_kimodo/g1-kimodo-generated/output_wave.csv",
    "twist2/example_motions/0807_yanjie_walk_003.pkl",
    "asap/g1_29dof_anneal_23dof/TairanTestbed/singles/0-motions_raw_tairantestbed_smpl_video_squat_level1_filter_amass.pkl",
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo", help="convert real clips, validate, compose them, run the sequence in MuJoCo, write .rrd and MCAP",
        description="Run the SkillMotion pipeline on an embedded default: real G1 clips from "
                    "../shared/motions (or --motions DIR, or $SKILLMOTION_MOTIONS) when present, "
                    "else generated clips.")
    p.add_argument("--out", type=Path, default=Path("demo_out"), help="output directory (default: demo_out)")
    p.add_argument("--motions", type=Path, default=None, help="a motions folder laid out like ../shared/motions "
                   "(it must hold the demo clips)")
    p.add_argument("--generated", action="store_true", help="use generated clips even where real ones exist")
    p.add_argument("--clips", type=args_.COUNT, default=4, help=f"how many real clips to convert, 1 to {len(DEMO_CLIPS)} (default: 4)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def find_motions(explicit: Path | None) -> Path | None:
    candidates = [explicit] if explicit else []
    if os.environ.get("SKILLMOTION_MOTIONS"):
        candidates.append(Path(os.environ["SKILLMOTION_MOTIONS"]))
    here = Path(__file__).resolve()
    candidates += [Path.cwd() / "../shared/motions", here.parents[1] / "../shared/motions"]
    for c in candidates:
        if c is not None and any((c / rel).is_file() for rel in DEMO_CLIPS):
            return c.resolve()
    return None


DEMO_SEGMENT_S = (3.0, 8.0)  # long clips (the salsa runs 36 s) are cut into skill-sized pieces
DEMO_PLAN = "walk, then squat, then wave, then dance"
DEMO_ORDER = ("walk", "squat", "wave", "dance")


def _plan(assets: list[SkillAsset]) -> str:
    """DEMO_PLAN over the skills the converted clips hold (fewer with --clips below 4)."""
    labels = {name for a in assets for name in (a.semantic.label, *a.semantic.aliases)}
    return ", then ".join(s for s in DEMO_ORDER if s in labels) or DEMO_PLAN


def real_clips(motions: Path, count: int) -> list[SkillAsset]:
    """Convert demo clips through the same pipeline as ``skillmotion convert --segment`` (detect, read, admit)."""
    chosen = [motions / rel for rel in DEMO_CLIPS if (motions / rel).is_file()][:count]
    assets = []
    for path in chosen:
        source = SourceFile(path=path, dataset=path.relative_to(motions).parts[0], explicit=True,
                            licence=licence_for(path))
        result = convert_file(source, segment_range=DEMO_SEGMENT_S)
        if result.error:
            raise ConversionError(result.error, path=path)
        assets.extend(result.assets)
    return assets


def _tracker_mirror(motions: Path | None) -> None:
    """The copy of the TWIST2 policy beside the motions folder (no registry has it) as the asset manager's mirror."""
    if motions is not None and (motions.parent / "trackers" / "twist2").is_dir():
        os.environ.setdefault("SKILLMOTION_ASSET_MIRROR", str(motions.parent / "trackers" / "twist2"))


def _pick_tracker() -> str:
    """twist2 when its policy can be had; otherwise holosoma's whole-body tracker (from PyPI)."""
    from skillmotion_io.assets import fetch
    from skillmotion_io.core.errors import AssetError

    try:
        fetch("twist2")
        return "twist2"
    except AssetError:
        return "holosoma-wbt-ppo"


def _check_arguments(args: argparse.Namespace) -> None:
    """--motions names a motions folder that holds demo clips, and --out a folder the demo may write."""
    from skillmotion_io.cli.common import no_input
    from skillmotion_io.cli.outputs import check_output
    from skillmotion_io.core.errors import UsageError

    if args.motions is not None:
        if not args.motions.exists():
            raise no_input(args.motions, "no such motions folder")
        if not any((args.motions / rel).is_file() for rel in DEMO_CLIPS):
            raise UsageError("holds none of the demo clips (" + ", ".join(DEMO_CLIPS) + "); pass a folder laid "
                             "out like ../shared/motions, or --generated", path=args.motions, field="--motions")
    if args.clips > len(DEMO_CLIPS):
        raise UsageError(f"--clips {args.clips}: the demo has {len(DEMO_CLIPS)} clips", field="--clips")
    check_output(args.out, kind="directory", option="--out")


def write_catalogue(library: Path, site: Path, composed: SkillAsset, logs: list[Path]) -> CatalogueSummary:
    """The composed sequence joins the library through the gate, and the library's catalogue is written
    with the sequence's run logs linked from its card."""
    from skillmotion_composer.api import write_composed
    from skillmotion_viewer.catalogue.build import build_catalogue

    written = write_composed(composed, library)
    return build_catalogue(library, site, runs={written.id: [p for p in logs if p.exists()]})


def run(args: argparse.Namespace) -> int:
    _check_arguments(args)
    out: Path = args.out
    motions = None if args.generated else find_motions(args.motions)
    _tracker_mirror(motions)
    steps = 7
    if motions is not None:
        source = f"real clips from {motions}"
        assets = real_clips(motions, args.clips)
    else:
        source = "generated clips (no ../shared/motions here)"
        assets = [admit(generated_clip(skill, seconds=6.0, seed=i)) for i, skill in enumerate(SKILLS)]
    say = (lambda text: None) if args.json else print
    say(f"[1/{steps}] converted {len(assets)} assets from {source}")
    files = []
    for asset in assets[:8]:
        stem = asset.id.replace("/", "__").replace("#", "_")
        for suffix in (".skm.zarr", ".mcap"):
            files.append(write_asset(asset, out / "assets" / f"{stem}{suffix}"))
    library = out / "library.skm-lib"
    from skillmotion_io.motion.standing import make_standing_asset

    standing = admit(make_standing_asset(), motion=True)
    with Library(library, mode="a") as lib:
        added = lib.add_many([*assets, standing], replace=True)
    say(f"[2/{steps}] wrote {len(files)} asset files under {out / 'assets'} and {added} assets (with the standing "
        f"bridge asset) into {library}")
    reports = [r for p in [*files, library] for r in validate_path(p)]
    invalid = [r for r in reports if not r.is_valid()]
    say(f"[3/{steps}] validated {len(reports)} assets (files and library entries): "
        f"{len(reports) - len(invalid)} valid, {len(invalid)} invalid")
    if not args.json:
        for r in invalid:
            for f in r.findings:
                print("      " + f.line(r.path))
        print(f"[4/{steps}] skillmotion info:")
        print_library(library_summary(library))
        print_asset(asset_summary(assets[0], str(files[0])))
    plan = _plan(assets) if motions is not None else "wave, then squat, then walk forward"
    sequence = out / "sequence.skm.zip"
    say(f'[5/{steps}] skillmotion compose "{plan}"')
    outcome = compose_into(library, instruction=plan, output=sequence)
    if not args.json:
        print_outcome(outcome)
    rc = exit_code(outcome)
    if rc != 0:
        return rc
    tracker = _pick_tracker()
    rrd, mcap = out / "sequence.rrd", out / "sequence.mcap"
    say(f"[6/{steps}] skillmotion run {sequence} --tracker {tracker} (MuJoCo), logging to {rrd} and {mcap}")
    record = run_reference(outcome.written, tracker, rrd=rrd, mcap=mcap)
    if not args.json:
        print_single(record)
        print(f"open the recording with: rerun {rrd}   (or skillmotion view {mcap} --spawn)")
    site = out / "catalogue"
    say(f"[7/{steps}] skillmotion catalogue {library} -o {site} (the sequence joins the library, its run linked)")
    catalogue = write_catalogue(library, site, outcome.composed.asset, [rrd, mcap])
    if args.json:
        print_json({"source": source, "library": library_summary(library),
                    "assets": [asset_summary(a, f"{library}#{a.id}") for a in assets],
                    "validated": len(reports), "invalid": [r.to_dict() for r in invalid],
                    "composed": outcome_dict(outcome), "run": record, "catalogue": catalogue.to_dict()})
    else:
        print(f"      {catalogue.assets} assets, {catalogue.size_bytes / 1e6:.1f} MB; open the catalogue with: "
              f"xdg-open {site / 'index.html'}   (or serve it: skillmotion catalogue {library} -o {site} --force "
              "--serve)")
    return EXIT_INVALID if invalid or record.get("error") else EXIT_OK
