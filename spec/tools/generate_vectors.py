"""Regenerate the conformance test vectors in spec/conformance/ deterministically.

    python spec/tools/generate_vectors.py [--out DIR]

Every vector is written with the reference implementation and then, for invalid
ones, damaged in exactly one way. The expected report beside each vector
(``NAME.expected.json``, a JSON list of finding codes) states the intent of that
damage; it is written from this table, never from running the validator, so the
conformance suite checks the validator against the spec and not against itself.
The tables are one file (over the project's 400 lines on purpose) so that every vector and the
damage it carries read side by side.
"""

from __future__ import annotations

import argparse
import itertools
import json
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from unittest.mock import patch

import numpy as np
import zarr
import zarr.storage
from mcap.writer import CompressionType, Writer

from skillmotion_io.codecs import write_asset
from skillmotion_io.codecs.mcap_asset import (
    METADATA_NAME,
    SCHEMA_NAME,
    TOPIC,
    _frame_messages,
    standalone_frame_schema,
)
from skillmotion_io.library.store import Library
from skillmotion_io.model import (
    Admission,
    Evidence,
    ExitFeasibility,
    SkillAsset,
    TrackerConfig,
    compute_boundaries,
)
from skillmotion_io.model.composition import Composition, CompositionBoundary, CompositionSegment
from skillmotion_io.motion.build import make_trajectory, rebuild_trajectory
from skillmotion_io.motion.synthetic import generated_clip
from skillmotion_io.rotations import from_wxyz, quat_rotate_inverse
from skillmotion_io.version import FORMAT_VERSION

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the vector modules beside this file

CREATED = "2026-01-01T00:00:00Z"
_DROP = object()  # a metadata edit's marker: remove the member
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "conformance"


def clip(skill: str = "wave", *, seconds: float = 2.0, fps: float = 30.0, **kw: object) -> SkillAsset:
    return generated_clip(skill, seconds=seconds, fps=fps, seed=7, created=CREATED, **kw)  # type: ignore[arg-type]


def with_arrays(asset: SkillAsset, *, keep_boundary: bool = False, **arrays: np.ndarray) -> SkillAsset:
    """The asset with arrays replaced; the checksum (and boundaries) follow the new arrays."""
    traj = asset.trajectory.with_arrays(**arrays)
    boundary = asset.boundary if keep_boundary else compute_boundaries(traj)
    return asset.replace(trajectory=traj, boundary=boundary)


def write_meta(path: Path, edit: Callable[[dict], None]) -> None:
    """Edit the SkillMotion metadata of a written .skm.zarr directory in place."""
    zjson = path / "zarr.json"
    doc = json.loads(zjson.read_text())
    edit(doc["attributes"]["skillmotion"])
    zjson.write_text(json.dumps(doc, indent=2))


def write_raw_mcap(asset: SkillAsset, path: Path, order: list[int] | None = None) -> None:
    msgs = list(_frame_messages(asset))
    order = order if order is not None else list(range(len(msgs)))
    with open(path, "wb") as fh:
        w = Writer(fh, use_chunking=False, compression=CompressionType.NONE)
        w.start(profile="skillmotion", library="skillmotion conformance generator")
        meta = asset.to_metadata()
        w.add_metadata(METADATA_NAME, {"format_version": meta["format_version"],
                                       "metadata": json.dumps(meta, sort_keys=True)})
        sid = w.register_schema(name=SCHEMA_NAME, encoding="jsonschema", data=standalone_frame_schema())
        cid = w.register_channel(topic=TOPIC, message_encoding="json", schema_id=sid)
        for seq, i in enumerate(order):
            t = int(round(seq * 1e9 / asset.trajectory.fps))
            w.add_message(cid, log_time=t, data=msgs[i], publish_time=t, sequence=seq)
        w.finish()


def zarr_vector_writer(d: Path, out: dict[str, list[str]], default: SkillAsset
                       ) -> Callable[..., Path]:
    """A function writing ``asset`` (``default`` unless given) as vector NAME under ``d``, its metadata
    edited by ``edit``, and recording its expected ``codes`` in ``out``."""
    def vector(name: str, codes: list[str], asset: SkillAsset = default,
               edit: Callable[[dict], None] | None = None) -> Path:
        p = d / name
        write_asset(asset, p)
        if edit is not None:
            write_meta(p, edit)
        out[name] = codes
        return p
    return vector


@contextmanager
def deterministic_library() -> Iterator[None]:
    """Library writes with a fixed commit time and chunk names numbered in order, so that library
    vectors regenerate byte for byte (the store names chunks randomly and stamps its commits)."""
    from skillmotion_io.library import snapshot

    counter = itertools.count()
    fixed = time.strptime(CREATED, "%Y-%m-%dT%H:%M:%SZ")
    clock = SimpleNamespace(strftime=lambda fmt, t=fixed: time.strftime(fmt, t), gmtime=lambda *_: fixed)
    names = SimpleNamespace(token_hex=lambda n: f"{next(counter):0{2 * n}x}")
    with patch.object(snapshot, "time", clock), patch.object(snapshot, "secrets", names):
        yield


def admitted(asset: SkillAsset) -> SkillAsset:
    ev = (Evidence(check="schema", result="pass", tool="skillmotion", tool_version="0.1.0", time=CREATED),
          Evidence(check="joint_limits", result="pass", tool="skillmotion", tool_version="0.1.0", time=CREATED,
                   measured={"max_excess_rad": 0.0}, codes=()))
    execution = replace(asset.execution, admission=Admission(status="admitted", evidence=ev),
                        tracker=TrackerConfig(name="twist2", version="1017_20k", config={"control_rate_hz": 50}))
    return asset.replace(execution=execution)


def trackability(tracker: str, result: str, **measured: object) -> Evidence:
    """A ``physical_trackability`` entry as the admission gate writes it (SPEC.md section 7.1)."""
    return Evidence(check="physical_trackability", result=result, tool=f"skillmotion.runner/{tracker}",
                    tool_version="0.1.0", time=CREATED, measured={"tracker": tracker, **measured})


def with_evidence(asset: SkillAsset, *entries: Evidence) -> SkillAsset:
    """``admitted(asset)`` with ``entries`` appended to its admission evidence."""
    return appended(admitted(asset), *entries)


def appended(asset: SkillAsset, *entries: Evidence) -> SkillAsset:
    """``asset`` with ``entries`` appended to its admission evidence, as they are."""
    adm = asset.execution.admission
    return asset.replace(execution=replace(asset.execution,
                                           admission=replace(adm, evidence=(*adm.evidence, *entries))))


def routed(asset: SkillAsset) -> SkillAsset:
    """The asset as a routed composition (SPEC.md section 5): a walk for holosoma-loco, a seam and a
    wave for TWIST2, the seam carrying the incoming skill's tracker."""
    T = asset.trajectory.num_frames
    a, b = T // 2 - 5, T // 2 + 5
    segments = (
        CompositionSegment(name="walk", kind="skill", start_frame=0, end_frame=a, asset_id="generated/walk",
                           source_frames=(0, a), tracker="holosoma-loco"),
        CompositionSegment(name="seam into wave", kind="seam", start_frame=a, end_frame=b, tracker="twist2"),
        CompositionSegment(name="wave", kind="skill", start_frame=b, end_frame=T, asset_id="generated/wave",
                           source_frames=(0, T - b), tracker="twist2"))
    boundary = CompositionBoundary(index=0, from_asset="generated/walk", to_asset="generated/wave", d=1.25,
                                   terms={"q": 0.75, "qd": 0.5}, decision="seam", seam_s=round((b - a) / 30, 6),
                                   exit_frame=a - 1, entry_frame=0, score=1.25, evidence={}, tracker="twist2")
    comp = Composition(method="choreo", plan=("walk", "wave"), segments=segments, boundaries=(boundary,),
                       config={"routing": {"trackers": ["twist2", "holosoma-loco"]}})
    prov = replace(asset.semantic.provenance, source_kind="composed", parents=("generated/walk", "generated/wave"),
                   composition=comp)
    return asset.replace(semantic=replace(asset.semantic, provenance=prov))


def tracked_pass(asset: SkillAsset) -> SkillAsset:
    """The asset admitted with a passing TWIST2 rollout from frame 0 (the evidence is entry 2)."""
    last = asset.trajectory.num_frames - 1
    return with_evidence(asset, trackability(
        "twist2", "pass", start_frame=0, mean_joint_error=0.0712, peak_joint_error=0.2315, fall_time=None,
        fall_cause=None, clip_duration_s=round(last / asset.trajectory.fps, 3), checked_exit_frames=[last],
        latest_feasible_exit_frame=last))


# ---------------------------------------------------------------------------- valid
def valid_vectors(d: Path) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    base = clip("wave")
    for name in ("minimal.skm.zarr", "minimal.skm.zip", "minimal.mcap"):
        write_asset(base, d / name)
        out[name] = []
    bodies = clip("walk_forward", dtype="float32", with_bodies=True)
    for name in ("bodies_float32.skm.zarr", "bodies_float32.mcap"):
        write_asset(bodies, d / name)
        out[name] = []

    # xyzw quaternions, body-frame velocities, locked wrists, tracker, evidence, tags
    src = clip("squat")
    t = src.trajectory
    quat = t.root_quat_wxyz()
    locked = tuple(n for n in t.joint_names if "wrist" in n)
    q = np.array(t.joint_pos)
    q[:, [t.joint_names.index(n) for n in locked]] = 0.0
    traj = make_trajectory(fps=t.fps, joint_names=t.joint_names, joint_pos=q, root_pos=t.root_pos,
                           root_quat_wxyz=quat, contacts=t.contacts, contact_confidence=t.contact_confidence)
    traj = traj.with_arrays(root_quat=from_wxyz(quat, "xyzw"), quaternion_order="xyzw",
                            root_lin_vel=quat_rotate_inverse(quat, traj.root_lin_vel), root_lin_vel_frame="body",
                            root_ang_vel=quat_rotate_inverse(quat, traj.root_ang_vel), root_ang_vel_frame="body")
    full = admitted(src.replace(trajectory=traj, boundary=compute_boundaries(traj)))
    full = full.replace(execution=replace(full.execution, locked_joints=locked),
                        semantic=replace(full.semantic, aliases=("squat down", "knee bend")))
    for name in ("conventions_xyzw_body_frame.skm.zip", "conventions_xyzw_body_frame.mcap"):
        write_asset(full, d / name)
        out[name] = []

    write_asset(clip("wave", profile_name="unitree_g1_23dof"), d / "profile_23dof.skm.zarr")
    out["profile_23dof.skm.zarr"] = []

    write_asset(clip("wave", fps=50.0), d / "rate_50hz.mcap")
    out["rate_50hz.mcap"] = ["SKM307"]

    p = d / "newer_minor.skm.zarr"
    write_asset(base, p)

    def newer(m: dict) -> None:
        m["format_version"] = "0.9"
        m["semantic"]["mood"] = "cheerful"  # a field from the future: ignored
        m["must_understand"] = ["/trajectory/joint_names"]  # understood by 0.1 readers

    write_meta(p, newer)
    out["newer_minor.skm.zarr"] = ["SKM203"]

    p = d / "older_minor_0_1.skm.zarr"  # a 0.1 asset is a valid 0.2 asset
    write_asset(base, p)
    write_meta(p, lambda m: m.__setitem__("format_version", "0.1"))
    out["older_minor_0_1.skm.zarr"] = []

    exit_b = replace(base.boundary.exit, feasibility=ExitFeasibility(
        feasible=False, latest_feasible_frame=base.trajectory.num_frames - 16, tracker="twist2", transition_s=0.5,
        stand_s=1.5, checked_frames=(base.trajectory.num_frames - 1, base.trajectory.num_frames - 16)))
    write_asset(base.replace(boundary=replace(base.boundary, exit=exit_b)), d / "exit_feasibility.skm.zarr")
    out["exit_feasibility.skm.zarr"] = []

    # execution evidence as composers read it: TWIST2 tracked the clip but fell leaving at its last frame
    # (warn, matching the exit feasibility); a second tracker passed from two start frames
    last, fps = base.trajectory.num_frames - 1, base.trajectory.fps
    warn_exit = replace(base.boundary.exit, feasibility=ExitFeasibility(
        feasible=False, latest_feasible_frame=last - 15, tracker="twist2", transition_s=0.5, stand_s=1.5,
        checked_frames=(last, last - 15)))
    evidenced = with_evidence(
        base.replace(boundary=replace(base.boundary, exit=warn_exit)),
        trackability("twist2", "warn", start_frame=0, mean_joint_error=0.0712, peak_joint_error=0.2315,
                     fall_time=round(last / fps + 0.84, 3), fall_cause="pelvis at 0.31 m",
                     clip_duration_s=round(last / fps, 3), checked_exit_frames=[last, last - 15],
                     latest_feasible_exit_frame=last - 15, exit_falls_after_clip_s=0.84),
        trackability("holosoma-wbt-ppo", "pass", start_frames=[0, 30], mean_joint_error=0.0538,
                     peak_joint_error=0.142, fall_time=None, fall_cause=None,
                     clip_duration_s=round(last / fps, 3), checked_exit_frames=[last],
                     latest_feasible_exit_frame=last))
    write_asset(evidenced, d / "execution_evidence.skm.zarr")
    out["execution_evidence.skm.zarr"] = []

    write_asset(routed(base), d / "routed_composition.skm.zarr")  # segments naming their trackers
    out["routed_composition.skm.zarr"] = []

    p = d / "unknown_field.skm.zarr"
    write_asset(base, p)
    write_meta(p, lambda m: m["semantic"].__setitem__("colour", "blue"))
    out["unknown_field.skm.zarr"] = ["SKM205"]

    p = d / "stale_boundary_profile.skm.zarr"
    write_asset(base, p)

    def stale(m: dict) -> None:  # as if the arrays had been edited after the descriptors were computed
        prof = m["boundary"]["exit"]["profile"]
        prof["joint_pos"] = [v + 0.1 for v in prof["joint_pos"]]

    write_meta(p, stale)
    out["stale_boundary_profile.skm.zarr"] = ["SKM508"]

    fast = clip("wave")
    fast_q = np.array(fast.trajectory.joint_pos)
    j = fast.trajectory.joint_names.index("right_wrist_pitch_joint")
    tt = np.arange(fast_q.shape[0]) / 30.0
    fast_q[:, j] = 1.2 * np.sin(2 * np.pi * 4.0 * tt)  # 30 rad/s peak: above the 22 rad/s limit
    fast_traj = make_trajectory(fps=30.0, joint_names=fast.trajectory.joint_names, joint_pos=fast_q,
                                root_pos=fast.trajectory.root_pos, root_quat_wxyz=fast.trajectory.root_quat_wxyz(),
                                contacts=fast.trajectory.contacts)
    write_asset(fast.replace(trajectory=fast_traj, boundary=compute_boundaries(fast_traj)),
                d / "fast_joint.skm.zarr")
    out["fast_joint.skm.zarr"] = ["SKM404"]

    with deterministic_library(), Library(d / "library.skm-lib", mode="a") as lib:
        lib.add_many([base, bodies.replace(id="generated/walk-bodies"), full.replace(id="generated/squat-full")])
    out["library.skm-lib"] = []
    import decision_vectors  # uses this module's helpers: imported once they are defined

    out.update(decision_vectors.valid(d))
    return out


# -------------------------------------------------------------------------- invalid
def invalid_vectors(d: Path) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    base = clip("wave")
    walk = clip("walk_forward")
    T = base.trajectory.num_frames

    zarr_vector = zarr_vector_writer(d, out, base)

    (d / "SKM101_not_a_zip.skm.zip").write_bytes(b"this is not a zip archive\n" * 4)
    out["SKM101_not_a_zip.skm.zip"] = ["SKM101"]

    p = zarr_vector("SKM102_corrupt_metadata_json.skm.zarr", ["SKM102"])
    (p / "zarr.json").write_text((p / "zarr.json").read_text()[:200])

    p = d / "SKM103_no_skillmotion_metadata.skm.zarr"
    zarr.create_group(zarr.storage.LocalStore(p), attributes={"other": 1}, zarr_format=3)
    zarr.create_array(zarr.storage.LocalStore(p), name="joint_pos", data=np.zeros((3, 29)), zarr_format=3)
    out[p.name] = ["SKM103"]

    p = zarr_vector("SKM104_missing_joint_vel.skm.zarr", ["SKM104"])
    shutil.rmtree(p / "joint_vel")

    p = zarr_vector("SKM105_truncated_chunk.skm.zarr", ["SKM105"])
    chunk = p / "joint_pos" / "c" / "0" / "0"
    chunk.write_bytes(chunk.read_bytes()[: len(chunk.read_bytes()) // 2])

    p = d / "SKM106_truncated.mcap"
    write_asset(base, p)
    p.write_bytes(p.read_bytes()[: int(p.stat().st_size * 0.6)])
    out[p.name] = ["SKM106"]

    p = zarr_vector("SKM107_checksum_mismatch.skm.zarr", ["SKM107"])
    shutil.rmtree(p / "contacts")
    zarr.create_array(zarr.storage.LocalStore(p), name="contacts", data=np.full((T, 2), 0.5),
                      chunks=(T, 2), attributes={"unit": "1"}, zarr_format=3)

    order = list(range(T))
    order[3], order[4] = order[4], order[3]
    write_raw_mcap(base, d / "SKM108_frames_out_of_order.mcap", order)
    out["SKM108_frames_out_of_order.mcap"] = ["SKM108"]

    zarr_vector("SKM201_missing_label.skm.zarr", ["SKM201"], edit=lambda m: m["semantic"].pop("label"))
    zarr_vector("SKM202_future_major.skm.zarr", ["SKM202"],
                edit=lambda m: m.__setitem__("format_version", "1.0"))

    def must(m: dict) -> None:
        m["format_version"] = "0.3"
        m["execution"]["safety_envelope"] = {"max_height_m": 2.0}
        m["must_understand"] = ["/execution/safety_envelope"]

    zarr_vector("SKM204_must_understand.skm.zarr", ["SKM203", "SKM204"], edit=must)

    bad = np.array(base.trajectory.joint_pos)[:, :28]
    p = zarr_vector("SKM301_joint_pos_shape.skm.zarr", ["SKM301"])
    shutil.rmtree(p / "joint_pos")
    zarr.create_array(zarr.storage.LocalStore(p), name="joint_pos", data=bad, chunks=bad.shape, zarr_format=3)

    p = zarr_vector("SKM302_dtype_mismatch.skm.zarr", ["SKM302"])
    shutil.rmtree(p / "root_pos")
    rp = np.asarray(base.trajectory.root_pos, dtype=np.float32)
    zarr.create_array(zarr.storage.LocalStore(p), name="root_pos", data=rp, chunks=rp.shape, zarr_format=3)

    nan_pos = np.array(base.trajectory.root_pos)
    nan_pos[10, 2] = np.nan
    write_asset(with_arrays(base, keep_boundary=True, root_pos=nan_pos), d / "SKM303_nan_root_pos.mcap")
    out["SKM303_nan_root_pos.mcap"] = ["SKM303"]

    zarr_vector("SKM304_non_unit_quaternion.skm.zip", ["SKM304"],
                asset=with_arrays(base, root_quat=np.array(base.trajectory.root_quat) * 1.01))
    zarr_vector("SKM305_num_frames_mismatch.skm.zarr", ["SKM305"],
                edit=lambda m: m["trajectory"].__setitem__("num_frames", T + 5))
    write_asset(clip("wave", seconds=20.0, fps=0.5), d / "SKM306_rate_0.5hz.skm.zarr")
    out["SKM306_rate_0.5hz.skm.zarr"] = ["SKM306"]
    zarr_vector("SKM308_body_names_without_arrays.skm.zarr", ["SKM308"],  # with body_pos's unit (else SKM201)
                edit=lambda m: m["trajectory"].update(body_names=["pelvis"], units={**m["trajectory"]["units"],
                                                                                     "body_pos": "m"}))
    zarr_vector("SKM401_unknown_profile.skm.zarr", ["SKM401"],
                edit=lambda m: m["execution"].__setitem__("embodiment", "unitree_h1_19dof"))

    def swap(m: dict) -> None:
        names = m["trajectory"]["joint_names"]
        names[0], names[6] = names[6], names[0]

    zarr_vector("SKM402_joint_order.skm.zarr", ["SKM402"], edit=swap)

    q = np.array(base.trajectory.joint_pos)
    q[:, base.trajectory.joint_names.index("left_knee_joint")] += 2.7  # 3.0 rad; the limit is 2.8798
    over = make_trajectory(fps=30.0, joint_names=base.trajectory.joint_names, joint_pos=q,
                           root_pos=base.trajectory.root_pos, root_quat_wxyz=base.trajectory.root_quat_wxyz(),
                           contacts=base.trajectory.contacts)
    zarr_vector("SKM403_knee_beyond_limit.skm.zarr", ["SKM403"],
                asset=base.replace(trajectory=over, boundary=compute_boundaries(over)))
    zarr_vector("SKM405_unknown_locked_joint.skm.zarr", ["SKM405"],
                edit=lambda m: m["execution"].__setitem__("locked_joints", ["left_pinky_joint"]))
    zarr_vector("SKM501_joint_vel_scaled.skm.zarr", ["SKM501"],
                asset=with_arrays(base, keep_boundary=True, joint_vel=np.array(base.trajectory.joint_vel) * 3.0))
    write_asset(with_arrays(walk, keep_boundary=True, root_lin_vel=np.zeros((walk.trajectory.num_frames, 3))),
                d / "SKM502_root_lin_vel_zero.mcap")
    out["SKM502_root_lin_vel_zero.mcap"] = ["SKM502"]
    zarr_vector("SKM503_root_ang_vel_spin.skm.zarr", ["SKM503"],
                asset=with_arrays(base, keep_boundary=True, root_ang_vel=np.tile([0.0, 0.0, 1.0], (T, 1))))
    contacts = np.array(base.trajectory.contacts)
    contacts[5:9, 0] = 1.5
    zarr_vector("SKM504_contacts_out_of_range.skm.zarr", ["SKM504"],
                asset=with_arrays(base, keep_boundary=True, contacts=contacts))
    conf = np.array(base.trajectory.contact_confidence)
    conf[0:4, 1] = -0.2
    zarr_vector("SKM505_confidence_negative.skm.zarr", ["SKM505"],
                asset=with_arrays(base, keep_boundary=True, contact_confidence=conf))
    zarr_vector("SKM506_window_outside_clip.skm.zarr", ["SKM506"],
                edit=lambda m: m["boundary"]["exit"].__setitem__("window", [T - 10, T + 10]))

    def cand(m: dict) -> None:
        m["boundary"]["entry"]["candidates"] = [0, 3, T - 1]

    zarr_vector("SKM507_candidate_outside_window.skm.zarr", ["SKM507"], edit=cand)

    # physical_trackability evidence (SPEC.md section 7.1): entry 2 of a passing TWIST2 rollout, damaged once
    tracked = tracked_pass(base)

    def measured(**change: object) -> Callable[[dict], None]:
        def edit(m: dict) -> None:
            entry = m["execution"]["admission"]["evidence"][2]["measured"]
            for key, value in change.items():
                if value is _DROP:
                    entry.pop(key)
                else:
                    entry[key] = value
        return edit

    zarr_vector("SKM512_evidence_missing_tracker.skm.zarr", ["SKM512"], asset=tracked,
                edit=measured(tracker=_DROP))
    zarr_vector("SKM512_evidence_negative_mean_error.skm.zarr", ["SKM512"], asset=tracked,
                edit=measured(mean_joint_error=-0.0712))
    zarr_vector("SKM512_evidence_peak_error_not_a_number.skm.zarr", ["SKM512"], asset=tracked,
                edit=measured(peak_joint_error="0.2315"))
    zarr_vector("SKM513_evidence_peak_below_mean.skm.zarr", ["SKM513"], asset=tracked,
                edit=measured(peak_joint_error=0.05))
    zarr_vector("SKM514_evidence_start_frame_outside_clip.skm.zarr", ["SKM514"], asset=tracked,
                edit=measured(start_frame=T))
    zarr_vector("SKM514_evidence_latest_exit_frame_outside_clip.skm.zarr", ["SKM514"], asset=tracked,
                edit=measured(latest_feasible_exit_frame=T))
    zarr_vector("SKM512_evidence_latest_exit_frame_not_checked.skm.zarr", ["SKM512"], asset=tracked,
                edit=measured(latest_feasible_exit_frame=T - 2))

    def tracker_not_a_string(m: dict) -> None:
        m["semantic"]["provenance"]["composition"]["segments"][0]["tracker"] = 7

    zarr_vector("SKM201_segment_tracker_not_a_string.skm.zarr", ["SKM201"], asset=routed(base),
                edit=tracker_not_a_string)

    p = d / "SKM601_broken_index.skm-lib"
    with deterministic_library(), Library(p, mode="a") as lib:
        lib.add(base)
    chunks = sorted((p / "index" / "chunks").glob("*.parquet"))  # the index of a format 0.3 library
    for chunk in chunks:
        chunk.write_bytes(b"not a parquet file\n")
    if not chunks:
        (p / "index.json").write_text(f'{{"format_version": "{FORMAT_VERSION}", "kind": "skillmotion-library", "assets": [')
    out[p.name] = ["SKM601"]
    import decision_vectors

    out.update(decision_vectors.invalid(d))
    return out


# ---------------------------------------------------------------------------- motion (layer 6)
def rebuilt(asset: SkillAsset, **changes: np.ndarray) -> SkillAsset:
    """The asset with some positions replaced and every derived array and boundary following them."""
    traj = rebuild_trajectory(asset.trajectory, **changes)
    return asset.replace(trajectory=traj, boundary=compute_boundaries(traj))


def write_measured(vector: Path, values: dict[str, list[dict[str, object]]]) -> None:
    """``NAME.measured.json``: the values each finding of a motion vector reports (SPEC.md section 13)."""
    vector.with_name(vector.name + ".measured.json").write_text(json.dumps(values, indent=2, sort_keys=True) + "\n")


def motion_vectors(d: Path) -> dict[str, list[str]]:
    """Vectors for the forward-kinematics layer (validated with it switched on)."""
    out: dict[str, list[str]] = {}
    base = clip("wave")  # feet resting on the floor
    write_asset(base, d / "standing_on_floor.skm.zarr")
    out["standing_on_floor.skm.zarr"] = []
    write_asset(clip("walk_forward", seconds=3.0), d / "walking.mcap")
    out["walking.mcap"] = []

    sunk = np.array(base.trajectory.root_pos)
    sunk[:, 2] -= 0.2
    write_asset(rebuilt(base, root_pos=sunk), d / "SKM509_sunk_20cm.skm.zarr")
    out["SKM509_sunk_20cm.skm.zarr"] = ["SKM509"]
    # 0.2 m below the standing clip, whose lowest foot geometry reaches 0.5 mm below the floor; every frame
    write_measured(d / "SKM509_sunk_20cm.skm.zarr", {"SKM509": [{"depth_m": 0.2005, "frames_over_limit": 61,
                                                            "tolerance": 0.001}]})

    dragged = np.array(base.trajectory.root_pos)
    dragged[:, 0] += np.arange(len(dragged)) / base.trajectory.fps * 1.0  # the standing body slides at 1 m/s
    write_asset(rebuilt(base, root_pos=dragged), d / "SKM510_feet_dragged.skm.zarr")
    out["SKM510_feet_dragged.skm.zarr"] = ["SKM510"]
    # both feet on the floor slide at 1 m/s over all 61 frames: 61 / 30 s from frame 0
    write_measured(d / "SKM510_feet_dragged.skm.zarr", {"SKM510": [
        {"foot": foot, "duration_s": round(61 / 30, 6), "start_frame": 0, "mean_speed_mps": 1.0, "tolerance": 0.001}
        for foot in ("left", "right")]})

    spiked = np.array(base.trajectory.joint_pos)
    elbow = base.trajectory.joint_names.index("left_elbow_joint")
    spiked[30, elbow] += 0.6  # one frame: 2 x 0.6 rad x 30^2 = 1080 rad/s^2
    write_asset(rebuilt(base, joint_pos=spiked), d / "SKM511_joint_spike.skm.zarr")
    out["SKM511_joint_spike.skm.zarr"] = ["SKM511"]
    write_measured(d / "SKM511_joint_spike.skm.zarr", {"SKM511": [{"joint": "left_elbow_joint", "frame": 30,
                                                              "acc": 1080.0, "tolerance": 1e-6}]})
    return out


def generate(out: Path) -> dict[str, dict[str, list[str]]]:
    result = {}
    for kind, fn in (("valid", valid_vectors), ("invalid", invalid_vectors), ("motion", motion_vectors)):
        d = out / kind
        if d.exists():
            shutil.rmtree(d)
        d.mkdir(parents=True)
        expected = fn(d)
        for p in d.rglob(".lock"):
            p.unlink()
        for name, codes in expected.items():
            (d / f"{name}.expected.json").write_text(json.dumps(sorted(set(codes))) + "\n")
        result[kind] = expected
    import boundary_vectors  # composition boundaries' transition records

    boundary_vectors.write(out, result)
    __import__("library_vectors").write(out, result)  # the library index: torn commit, damaged chunk, 0.2
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args()
    result = generate(args.out)
    print(f"wrote {len(result['valid'])} valid, {len(result['invalid'])} invalid and {len(result['motion'])} motion "
          f"vectors under {args.out}")


if __name__ == "__main__":
    main()
