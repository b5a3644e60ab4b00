"""Source converters on files written here (always) and on ../shared/motions (when present)."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import joblib
import numpy as np
import pytest

from skillmotion_io.converters import available_converters, get_converter
from skillmotion_io.converters.detect import detect_format
from skillmotion_io.converters.resample import target_times
from skillmotion_io.core.errors import ConversionError
from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.motion.normalize import normalize_clip
from skillmotion_io.rotations import from_wxyz, quat_rotate, yaw_quat
from skillmotion_io.validation import validate_asset

P29 = get_profile("unitree_g1_29dof")
P23 = get_profile("unitree_g1_23dof")
FORMATS = ("unitree-csv", "kimodo-csv", "beyondmimic-npz", "holosoma-npz", "phc-pkl", "gmr-pkl", "hdmi-npz")


def motion(T: int = 90, dof: int = 29, fps: float = 30.0, yaw0: float = 0.7):
    """A smooth source motion: joints oscillating about the home pose, root walking and turning."""
    t = np.arange(T) / fps
    profile = P29 if dof == 29 else P23
    q = profile.default_pose + 0.2 * np.sin(2 * np.pi * 0.8 * t)[:, None] * np.linspace(0.2, 1, dof)
    yaw = yaw0 + 0.3 * t
    quat = yaw_quat(yaw)
    pos = np.stack([1.5 + 0.4 * t, -2.0 + 0.1 * t, np.full(T, 0.78)], axis=1)
    return q, pos, quat


def write_source(fmt: str, d: Path, *, dof: int = 29, fps: float = 30.0, T: int = 90) -> Path:
    q, pos, quat = motion(T, dof, fps)
    if fmt in ("unitree-csv", "kimodo-csv"):
        order = "xyzw" if fmt == "unitree-csv" else "wxyz"
        path = d / f"clip_{fmt}.csv"
        np.savetxt(path, np.hstack([pos, from_wxyz(quat, order), q]), delimiter=",")
        if fmt == "unitree-csv":
            path.with_suffix(".json").write_text(json.dumps({"fps": fps}))
        return path
    if fmt == "phc-pkl":
        path = d / "clip.pkl"
        joblib.dump({"clip": {"root_trans_offset": pos.astype(np.float32), "root_rot": from_wxyz(quat, "xyzw"),
                              "dof": q.astype(np.float32), "pose_aa": np.zeros((T, 27, 3), np.float32), "fps": 30}},
                    path)
        return path
    if fmt == "gmr-pkl":
        path = d / "clip_gmr.pkl"
        with open(path, "wb") as fh:
            pickle.dump({"fps": fps, "root_pos": pos, "root_rot": from_wxyz(quat, "xyzw"), "dof_pos": q,
                         "local_body_pos": np.zeros((T, 38, 3), np.float32), "link_body_list": ["pelvis"] * 38}, fh)
        return path
    bodies = len(P29.body_names)
    body_pos = np.repeat(pos[:, None], bodies, axis=1) + np.linspace(0, 0.5, bodies)[None, :, None]
    body_quat = np.repeat(quat[:, None], bodies, axis=1)
    body_pos[:, 0] = pos
    if fmt == "beyondmimic-npz":
        path = d / "clip_bm.npz"
        np.savez(path, fps=np.array([fps]), joint_pos=q, joint_vel=np.gradient(q, 1 / fps, axis=0),
                 body_pos_w=body_pos, body_quat_w=body_quat)
        return path
    if fmt == "holosoma-npz":
        path = d / "clip_holo.npz"
        names = np.array(["world", *P29.body_names])
        np.savez(path, fps=np.array([int(fps)]), joint_pos=np.hstack([pos, quat, q]),
                 joint_vel=np.zeros((T, 35)), joint_names=np.array(P29.joint_names), body_names=names,
                 body_pos_w=np.concatenate([np.zeros((T, 1, 3)), body_pos], axis=1),
                 body_quat_w=np.concatenate([np.tile([1.0, 0, 0, 0], (T, 1, 1)), body_quat], axis=1))
        return path
    if fmt == "hdmi-npz":
        path = d / "clip_hdmi.npz"
        np.savez(path, joint_pos=q, joint_vel=np.zeros_like(q), body_pos_w=body_pos, body_quat_w=body_quat,
                 object_contact=np.zeros((T, 2)))
        path.with_suffix(".json").write_text(json.dumps({"fps": fps, "joint_names": list(P29.joint_names),
                                                         "body_names": list(P29.body_names)}))
        return path
    raise AssertionError(fmt)


def convert(path: Path, fmt: str):
    [clip] = get_converter(fmt).read(path)
    return clip, normalize_clip(clip, dataset="test", licence="CC0-1.0", converter=fmt, converter_version="0")


def test_every_format_is_registered():
    assert set(FORMATS) <= set(available_converters())


@pytest.mark.parametrize("fmt", FORMATS)
def test_detected_converted_and_valid(fmt, tmp_path):
    path = write_source(fmt, tmp_path)
    detection = detect_format(path)
    assert detection.format_id == fmt, detection.reason
    clip, asset = convert(path, fmt)
    assert validate_asset(asset).findings == []
    q, pos, quat = motion()
    # joints round-trip to the source's order exactly at the shared instants (same rate here)
    assert np.allclose(asset.trajectory.joint_pos, q, atol=1e-5)
    # the root starts at the origin facing +x, and the path keeps its shape
    t = asset.trajectory
    assert np.allclose(t.root_pos[0, :2], 0.0, atol=1e-6)
    assert abs(np.arctan2(2 * t.root_quat_wxyz()[0, 3] * t.root_quat_wxyz()[0, 0], 1)) < 1e-6
    step_src = np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1)
    step_out = np.linalg.norm(np.diff(t.root_pos[:, :2], axis=0), axis=1)
    assert np.allclose(step_src, step_out, atol=1e-5)
    details = asset.semantic.provenance.details
    assert np.allclose(details["removed_planar_offset_m"], pos[0, :2], atol=1e-5)


def test_csv_detection_says_which_quaternion_order(tmp_path):
    path = write_source("kimodo-csv", tmp_path)
    reason = detect_format(path).reason
    assert "w,x,y,z keeps the pelvis upright in 100%" in reason


def test_23_dof_clips_get_locked_wrists(tmp_path):
    path = write_source("gmr-pkl", tmp_path, dof=23)
    clip, asset = convert(path, "gmr-pkl")
    assert asset.trajectory.num_joints == 29
    wrists = [n for n in P29.joint_names if "wrist" in n]
    assert asset.execution.locked_joints == tuple(wrists)
    idx = [P29.joint_names.index(n) for n in wrists]
    assert np.all(asset.trajectory.joint_pos[:, idx] == 0.0)
    others = [P29.joint_names.index(n) for n in P23.joint_names]
    assert np.allclose(asset.trajectory.joint_pos[:, others], clip.joint_pos, atol=1e-6)


def test_non_integer_rate_is_resampled_exactly(tmp_path):
    fps = 29.87626854359289  # twist2's rate
    path = write_source("gmr-pkl", tmp_path, fps=fps, T=300)
    clip, asset = convert(path, "gmr-pkl")
    times = target_times(300, fps, 30.0)
    assert asset.trajectory.num_frames == len(times) and times[-1] <= 299 / fps
    # back to the source's instants: linear interpolation error of a smooth motion only
    src_t = np.arange(300) / fps
    back = np.stack([np.interp(src_t, times, asset.trajectory.joint_pos[:, j]) for j in range(29)], axis=1)
    inside = src_t <= times[-1]
    assert np.abs(back[inside] - clip.joint_pos[inside]).max() < 2e-3
    assert asset.semantic.provenance.source_fps == fps


def test_root_orientation_is_slerped_not_componentwise(tmp_path):
    path = write_source("gmr-pkl", tmp_path, fps=60.0, T=121)
    _, asset = convert(path, "gmr-pkl")
    norms = np.linalg.norm(asset.trajectory.root_quat, axis=1)
    assert np.allclose(norms, 1.0, atol=1e-12)
    heading = quat_rotate(asset.trajectory.root_quat_wxyz(), np.array([1.0, 0, 0]))
    yaw = np.unwrap(np.arctan2(heading[:, 1], heading[:, 0]))
    assert np.allclose(np.diff(yaw), 0.3 / 30, atol=1e-9)  # constant turn rate survives resampling


@pytest.mark.parametrize(("name", "content", "message"), [
    ("empty.csv", "", "frames"),
    ("cols.csv", "1,2,3\n4,5,6\n", "columns"),
    ("nan.csv", ",".join(["nan"] * 36) + "\n" + ",".join(["0"] * 36) + "\n", "non-finite"),
])
def test_bad_csv_inputs_are_clear_errors(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(ConversionError) as err:
        get_converter("unitree-csv").read(path, fps=30.0)
    assert message in str(err.value) and str(path) in str(err.value)


def test_upside_down_root_is_not_detected_as_a_csv_format(tmp_path):
    q, pos, quat = motion()
    flipped = np.tile([0.0, 1.0, 0.0, 0.0], (len(q), 1))  # 180 degrees about x in both readings
    path = tmp_path / "flip.csv"
    np.savetxt(path, np.hstack([pos, flipped, q]), delimiter=",")
    detection = detect_format(path)
    assert detection.format_id is None and "upside down" in detection.reason


def test_unrelated_and_truncated_files(tmp_path):
    (tmp_path / "README.md").write_text("# notes")
    assert detect_format(tmp_path / "README.md").format_id is None
    path = write_source("beyondmimic-npz", tmp_path)
    cut = tmp_path / "cut.npz"
    cut.write_bytes(path.read_bytes()[:1000])
    assert detect_format(cut).format_id is None
    with pytest.raises(ConversionError):
        get_converter("beyondmimic-npz").read(cut)


def test_malicious_pickle_is_refused(tmp_path):
    class Exploit:
        def __reduce__(self):
            return (print, ("this must never run",))

    path = tmp_path / "evil.pkl"
    with open(path, "wb") as fh:
        pickle.dump({"fps": 30.0, "root_pos": Exploit(), "root_rot": 0, "dof_pos": 0}, fh)
    assert detect_format(path).format_id is None
    with pytest.raises(ConversionError) as err:
        get_converter("gmr-pkl").read(path)
    assert "refusing to load" in str(err.value)


@pytest.mark.slow
def test_every_shared_motion_file_is_read(shared_motions):
    counts: dict[str, int] = {}
    for path in sorted(p for p in shared_motions.rglob("*") if p.is_file()):
        detection = detect_format(path)
        if detection.format_id is None:
            assert path.suffix not in (".csv", ".npz", ".pkl"), (path, detection.reason)
            continue
        counts[detection.format_id] = counts.get(detection.format_id, 0) + 1
        for clip in get_converter(detection.format_id).read(path):
            asset = normalize_clip(clip, dataset=path.relative_to(shared_motions).parts[0], licence=None,
                                   converter=detection.format_id, converter_version="0")
            assert asset.trajectory.fps == 30.0
            # format-level problems never occur; joint limits and speeds are the admission gate's job
            assert set(validate_asset(asset).codes) <= {"SKM403", "SKM404"}, path
    sources = [p for p in shared_motions.rglob("*") if p.is_file() and p.suffix in (".csv", ".npz", ".pkl")]
    assert sum(counts.values()) == len(sources)  # every source file is read, by exactly one format
    # the shared data holds clips in six formats: each is detected at least once
    assert set(counts) == {"unitree-csv", "kimodo-csv", "beyondmimic-npz", "holosoma-npz", "phc-pkl", "gmr-pkl"}


@pytest.mark.parametrize(("stem", "category", "label", "aliases"), [
    ("J_Dance2_Salsa", "dance", "dance", ("salsa", "salsa dance", "J_Dance2_Salsa")),
    ("0807_yanjie_walk_003", None, "walk", ("0807_yanjie_walk_003",)),
    ("0-motions_raw_tairantestbed_smpl_video_squat_level1_filter_amass", None, "squat",
     ("0-motions_raw_tairantestbed_smpl_video_squat_level1_filter_amass",)),
    ("0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass", None, "jump forward",
     ("jump", "forward")),  # a name over 64 characters is no alias (provenance keeps the file name)
    ("motion_crawl_slope", None, "crawl slope", ("crawl", "slope", "motion_crawl_slope")),
])
def test_labels_from_file_names(stem, category, label, aliases):
    from skillmotion_io.motion.normalize import label_from_name

    assert label_from_name(stem, category) == (label, aliases)
