"""Conformance vectors for the decisions of SPEC.md that an implementer could otherwise guess.

Each vector pins one decision: which code wins when two could apply (section 11.1), how
velocities are compared (section 4.3), how a newer MINOR's fields and values are read
(VERSIONING.md), what a Zarr or MCAP container may legally hold (sections 8 and 9), and the
metadata rules that carry their own code. ``generate_vectors.py`` calls these functions;
like its own tables they return the intended codes, never a validator's output.
"""

from __future__ import annotations

import json
import shutil
import struct
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import zarr
import zarr.storage
from generate_vectors import (
    CREATED,
    appended,
    clip,
    routed,
    tracked_pass,
    with_arrays,
    write_meta,
    zarr_vector_writer,
)
from zarr.codecs import BytesCodec

from skillmotion_io.codecs import write_asset
from skillmotion_io.model import Evidence, ExitFeasibility, SkillAsset, compute_boundaries
from skillmotion_io.motion.build import make_trajectory
from skillmotion_io.rotations import from_wxyz, quat_mul, quat_rotate_inverse
from skillmotion_io.spec_resources import array_specs

FUTURE = "0.9"  # a newer MINOR than any reader of MAJOR 0 implements yet
NEGATIVE_NAN = struct.unpack("<d", bytes.fromhex("000000000000f8ff"))[0]  # 0xfff8...: what 0/0 gives on x86


def _axis_quat(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    half = 0.5 * angle[:, None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=1)


def rotating(seconds: float = 2.0) -> SkillAsset:
    """The wave clip on a root that turns 1.5 rad/s about z while rolling and pitching, moving on an arc:
    world and body frames differ by up to 3 rad, so a velocity in the wrong frame fails by far."""
    base = clip("wave", seconds=seconds)
    t = base.trajectory
    time = np.arange(t.num_frames) / t.fps
    yaw = _axis_quat(np.array([0.0, 0.0, 1.0]), 1.5 * time)
    roll = _axis_quat(np.array([1.0, 0.0, 0.0]), 0.2 * np.sin(2 * np.pi * 0.7 * time))
    pitch = _axis_quat(np.array([0.0, 1.0, 0.0]), 0.15 * np.sin(2 * np.pi * 0.5 * time + 0.4))
    quat = quat_mul(yaw, quat_mul(pitch, roll))
    root = np.array(t.root_pos)
    root[:, 0] += 0.4 * np.sin(0.75 * time)
    root[:, 1] += 0.4 * (1.0 - np.cos(0.75 * time))
    traj = make_trajectory(fps=t.fps, joint_names=t.joint_names, joint_pos=t.joint_pos, root_pos=root,
                           root_quat_wxyz=quat, contacts=t.contacts, contact_confidence=t.contact_confidence)
    return base.replace(id="generated/wave-turning", trajectory=traj, boundary=compute_boundaries(traj))


def in_conventions(asset: SkillAsset, order: str, vel_frame: str, *, flip_signs: bool = False) -> SkillAsset:
    """The same motion stored in quaternion ``order`` with velocities in ``vel_frame`` (world or body);
    ``flip_signs`` negates every third quaternion (the same rotations, sign-discontinuous)."""
    t = asset.trajectory
    quat = t.root_quat_wxyz()
    stored = np.array(quat)
    if flip_signs:
        stored[::3] *= -1.0
    lin, ang = np.array(t.root_lin_vel), np.array(t.root_ang_vel)
    if vel_frame == "body":
        lin, ang = quat_rotate_inverse(quat, lin), quat_rotate_inverse(quat, ang)
    traj = t.with_arrays(root_quat=from_wxyz(stored, order), quaternion_order=order, root_lin_vel=lin,
                         root_lin_vel_frame=vel_frame, root_ang_vel=ang, root_ang_vel_frame=vel_frame)
    return asset.replace(trajectory=traj)


def _future_members(m: dict[str, Any]) -> None:
    """A member from a newer MINOR inside every object that VERSIONING.md says may grow."""
    m["boundary"]["exit"]["feasibility"]["x_settle_s"] = 0.8
    comp = m["semantic"]["provenance"]["composition"]
    comp["segments"][1]["x_blend_shape"] = "cosine"
    comp["boundaries"][0]["x_margin"] = 0.1
    comp["boundaries"][0]["verification"] = {"tried": 2, "survived": 1, "chosen": 0, "wall_s": 1.5,
                                             "x_seeds": [1, 2]}


def _feasible_routed() -> SkillAsset:
    base = clip("wave")
    last = base.trajectory.num_frames - 1
    exit_b = replace(base.boundary.exit, feasibility=ExitFeasibility(
        feasible=True, latest_feasible_frame=last, tracker="twist2", transition_s=0.5, stand_s=1.5,
        checked_frames=(last, last - 15)))
    return routed(base.replace(boundary=replace(base.boundary, exit=exit_b)))


def big_endian(asset: SkillAsset, path: Path) -> None:
    """``asset`` as a Zarr group whose arrays use a big-endian ``bytes`` codec (Zarr v3 core)."""
    write_asset(asset, path)
    store = zarr.storage.LocalStore(path)
    units = {a.name: a.unit for a in array_specs()}
    for name, arr in asset.trajectory.arrays().items():
        shutil.rmtree(path / name)
        zarr.create_array(store, name=name, data=np.ascontiguousarray(arr), chunks=arr.shape,
                          serializer=BytesCodec(endian="big"), attributes={"unit": units[name]}, zarr_format=3)


def valid(d: Path) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    turning = rotating()
    for name, order, frame, flip in (("rotating_root_wxyz_world.skm.zarr", "wxyz", "world", False),
                                     ("rotating_root_xyzw_body.skm.zarr", "xyzw", "body", False),
                                     ("rotating_root_wxyz_body_sign_flips.mcap", "wxyz", "body", True),
                                     ("rotating_root_xyzw_world_sign_flips.skm.zip", "xyzw", "world", True)):
        write_asset(in_conventions(turning, order, frame, flip_signs=flip), d / name)
        out[name] = []

    write_asset(clip("wave", seconds=1 / 30), d / "two_frames.skm.zarr")  # T = 2: no interior frame
    out["two_frames.skm.zarr"] = []

    big_endian(clip("wave"), d / "big_endian_arrays.skm.zarr")
    out["big_endian_arrays.skm.zarr"] = []

    write_asset(robust(clip("wave")), d / "robustness_evidence_sim2real.skm.zarr")  # section 7.2
    out["robustness_evidence_sim2real.skm.zarr"] = []

    p = d / "newer_minor_fields_in_every_object.skm.zarr"
    write_asset(_feasible_routed(), p)

    def future(m: dict[str, Any]) -> None:
        m["format_version"] = FUTURE
        _future_members(m)

    write_meta(p, future)
    out[p.name] = ["SKM203"]

    p = d / "unknown_fields_in_every_object.skm.zarr"  # the same members in the reader's own MINOR
    write_asset(_feasible_routed(), p)
    write_meta(p, _future_members)
    out[p.name] = ["SKM205"]

    p = d / "duration_mismatch.skm.zarr"
    write_asset(clip("wave"), p)
    write_meta(p, lambda m: m["semantic"]["attributes"].__setitem__("duration_s", 3.0))
    out[p.name] = ["SKM310"]
    return out


def invalid(d: Path) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    base = clip("wave")
    T = base.trajectory.num_frames
    vector = zarr_vector_writer(d, out, base)
    turning = rotating()

    # precedence of the checksum (section 11.1): only arrays that pass their own checks are hashed
    p = vector("SKM303_negative_nan_stale_checksum.skm.zarr", ["SKM303"])
    q = np.array(base.trajectory.joint_pos)
    q[12, 3] = NEGATIVE_NAN
    shutil.rmtree(p / "joint_pos")
    zarr.create_array(zarr.storage.LocalStore(p), name="joint_pos", data=q, chunks=q.shape,
                      attributes={"unit": "rad"}, zarr_format=3)

    f32 = clip("wave", dtype="float32")
    qd = np.array(f32.trajectory.joint_vel)
    qd[7, 10] = np.inf  # written as null in its frame message, read back as NaN
    write_asset(with_arrays(f32, keep_boundary=True, joint_vel=qd), d / "SKM303_infinity_float32.mcap")
    out["SKM303_infinity_float32.mcap"] = ["SKM303"]

    # an absent chunk reads as the fill value under Zarr v3 (writers omit chunks that are all fill value):
    # only the checksum can tell that a chunk was deleted
    p = vector("SKM107_deleted_chunk.skm.zarr", ["SKM107"])
    qpos = np.asarray(base.trajectory.joint_pos)
    shutil.rmtree(p / "joint_pos")
    zarr.create_array(zarr.storage.LocalStore(p), name="joint_pos", data=qpos, chunks=(T // 2 + 1, qpos.shape[1]),
                      attributes={"unit": "rad"}, zarr_format=3)
    (p / "joint_pos" / "c" / "1" / "0").unlink()

    p = vector("SKM101_zarr_json_describes_an_array.skm.zarr", ["SKM101"])
    doc = json.loads((p / "zarr.json").read_text())
    doc["node_type"] = "array"
    (p / "zarr.json").write_text(json.dumps(doc, indent=2))

    # velocities: the frame and the quaternion order decide the comparison (section 4.3)
    body = in_conventions(turning, "wxyz", "body")
    write_asset(body, d / "SKM502_SKM503_body_velocities_declared_world.skm.zarr")
    write_meta(d / "SKM502_SKM503_body_velocities_declared_world.skm.zarr", lambda m: m["trajectory"].update(
        root_lin_vel_frame="world", root_ang_vel_frame="world"))
    out["SKM502_SKM503_body_velocities_declared_world.skm.zarr"] = ["SKM502", "SKM503"]
    p = d / "SKM503_xyzw_quaternions_declared_wxyz.skm.zarr"
    write_asset(in_conventions(turning, "xyzw", "world"), p)
    write_meta(p, lambda m: m["trajectory"].__setitem__("quaternion_order", "wxyz"))
    out[p.name] = ["SKM503"]

    # versioning: a newer MINOR's enum value, and must_understand within the reader's own MINOR
    def new_value(listed: bool) -> Any:
        def edit(m: dict[str, Any]) -> None:
            m["format_version"] = FUTURE
            m["trajectory"]["root_lin_vel_frame"] = "heading"
            if listed:
                m["must_understand"] = ["/trajectory/root_lin_vel_frame"]
        return edit

    vector("SKM204_new_enum_value.skm.zarr", ["SKM203", "SKM204"], edit=new_value(True))
    vector("SKM201_new_enum_value_not_listed.skm.zarr", ["SKM201", "SKM203"], edit=new_value(False))

    def same_minor_must(m: dict[str, Any]) -> None:
        m["execution"]["safety_envelope"] = {"max_height_m": 2.0}
        m["must_understand"] = ["/execution/safety_envelope"]

    vector("SKM204_must_understand_same_minor.skm.zarr", ["SKM204"], edit=same_minor_must)

    # frames of the execution evidence: a negative frame is outside the clip (SKM514, not SKM512)
    def negative_start(m: dict[str, Any]) -> None:
        m["execution"]["admission"]["evidence"][2]["measured"]["start_frame"] = -1

    vector("SKM514_evidence_negative_start_frame.skm.zarr", ["SKM514"], asset=tracked_pass(base), edit=negative_start)

    # metadata rules with their own codes
    vector("SKM309_reference_rate_differs_from_fps.skm.zarr", ["SKM309"],
           edit=lambda m: m["execution"]["interface"].__setitem__("reference_rate_hz", 50.0))
    bodies = clip("walk_forward", with_bodies=True)
    vector("SKM201_body_pos_unit_missing.skm.zarr", ["SKM201"], asset=bodies,
           edit=lambda m: m["trajectory"]["units"].pop("body_pos"))
    vector("SKM515_profile_frame_not_window_start.skm.zarr", ["SKM515"],
           edit=lambda m: m["boundary"]["entry"]["profile"].__setitem__("frame", 1))

    def gap(m: dict[str, Any]) -> None:
        m["semantic"]["provenance"]["composition"]["segments"][2]["start_frame"] += 2

    vector("SKM516_segments_leave_a_gap.skm.zarr", ["SKM516"], asset=routed(base), edit=gap)

    def not_checked(m: dict[str, Any]) -> None:
        m["boundary"]["exit"]["feasibility"]["latest_feasible_frame"] = T - 3

    vector("SKM517_feasible_frame_not_checked.skm.zarr", ["SKM517"], asset=_feasible_routed(), edit=not_checked)

    # robustness evidence (section 7.2): survived counts draws, so it cannot exceed them
    def more_survived(m: dict[str, Any]) -> None:
        m["execution"]["admission"]["evidence"][3]["measured"]["survived"] = 5

    vector("SKM518_robustness_survived_above_draws.skm.zarr", ["SKM518"], asset=robust(base), edit=more_survived)
    return out


def robust(asset: SkillAsset) -> SkillAsset:
    """``tracked_pass(asset)`` with robustness evidence as entry 3: TWIST2 got through 3 of 4 draws of sim2real."""
    entry = Evidence(check="perturbed_trackability", result="warn", tool="skillmotion.runner/twist2",
                     tool_version="0.1.0", time=CREATED,
                     measured={"tracker": "twist2", "conditions": "sim2real", "draws": 4, "survived": 3,
                               "seeds": [0, 1, 2, 3], "start_frame": 0, "mean_joint_error": 0.0931,
                               "fall_times": [2.46]})
    return appended(tracked_pass(asset), entry)
