"""``skillmotion export``: every exporter round-trips real clips through the project's own converters,
body states agree with an independent MuJoCo pass, a composed sequence goes to an mjlab NPZ.
"""

from __future__ import annotations

import json
import pickle
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from skillmotion_io.cli.main import main
from skillmotion_io.codecs import write_asset
from skillmotion_io.converters import get_converter
from skillmotion_io.converters.resample import resample_linear, resample_quat, target_times
from skillmotion_io.exporters import available_exporters, get_exporter
from skillmotion_io.exporters.job import relative_name
from skillmotion_io.ingest.convert_job import SourceFile, convert_file
from skillmotion_io.library.store import Library
from skillmotion_io.model import Admission
from skillmotion_io.rotations import quat_conj, quat_mul, quat_rotate_inverse, quat_to_rotvec

pytestmark = pytest.mark.shared

# a g1_moves CSV clip (60 Hz source), a TWIST2 GMR pickle (29.87 Hz), a 23-DoF GMT pickle (locked wrists)
CLIPS = ("g1_moves/bonus/B_Fence2/retarget/B_Fence2.csv", "twist2/example_motions/0807_yanjie_walk_001.pkl",
         "gmt/motions/squat.pkl")
FORMATS = {"beyondmimic-npz": ".npz", "holosoma-npz": ".npz", "unitree-csv": ".csv", "gmr-pkl": ".pkl"}
TOL = 1e-5
NPZ_KEYS = {"fps", "joint_pos", "joint_vel", "body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w"}


@pytest.fixture(scope="module")
def assets(shared_motions):
    out = []
    for rel in CLIPS:
        result = convert_file(SourceFile(path=shared_motions / rel, dataset=rel.split("/")[0], explicit=True))
        assert result.assets, result.error
        out.append(result.assets[0])
    return out


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle between two w,x,y,z quaternion sequences (sign-agnostic)."""
    return np.linalg.norm(quat_to_rotvec(quat_mul(a, quat_conj(b))), axis=-1) % (2 * np.pi)


def _at(asset, fps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joints, root position and root orientation of ``asset`` at ``fps`` (per-column np.interp for
    joints and position, an independent linear interpolation; slerp for the orientation)."""
    tr = asset.trajectory
    times = target_times(tr.num_frames, tr.fps, fps)
    src = np.arange(tr.num_frames) / tr.fps
    q = np.stack([np.interp(times, src, c) for c in np.asarray(tr.joint_pos, float).T], axis=1)
    pos = np.stack([np.interp(times, src, c) for c in np.asarray(tr.root_pos, float).T], axis=1)
    return q, pos, resample_quat(tr.root_quat_wxyz(), tr.fps, times)


def _rates(format_id: str) -> list[float]:
    cls = available_exporters()[format_id]
    return list(cls.rates) if cls.rates else sorted({cls.default_fps or 30.0, 30.0, 60.0})


def test_help_lists_every_format_and_what_it_drops(capsys):
    with pytest.raises(SystemExit):
        main(["export", "--help"])
    out = capsys.readouterr().out
    for format_id in FORMATS:
        assert format_id in out
    assert "foot contacts" in out and "labels" in out


@pytest.mark.parametrize("format_id", list(FORMATS))
def test_round_trip_through_the_projects_converter(format_id, assets, tmp_path):
    """Exported at each rate and read back by the converter: joints, root pose to 1e-5 at that rate."""
    exporter = get_exporter(format_id)
    converter = get_converter(format_id)
    for asset in assets:
        for fps in _rates(format_id):
            path = tmp_path / f"{asset.id.replace('/', '_')}_{fps:g}{FORMATS[format_id]}"
            written = exporter.write(asset, path, fps=exporter.rate(asset, fps))
            assert written.path == path and written.fps == fps
            clip = converter.read(path)[0]
            q, pos, quat = _at(asset, fps)
            assert clip.fps == pytest.approx(fps)
            assert clip.joint_pos.shape == q.shape
            assert np.abs(clip.joint_pos - q).max() < TOL, (asset.id, fps)
            assert np.abs(clip.root_pos - pos).max() < TOL, (asset.id, fps)
            assert _angle(clip.root_quat_wxyz, quat).max() < TOL, (asset.id, fps)
    assert not list(tmp_path.glob(".*tmp-*"))  # atomic writes leave no temporaries


@pytest.mark.parametrize("format_id", list(FORMATS))
def test_exported_file_converts_back_into_the_same_asset(format_id, assets, tmp_path):
    """The whole conversion pipeline (detection, normalisation) on an export at the asset's own rate gives
    the asset's trajectory back (levelling off: re-levelling an already levelled clip is not an identity)."""
    exporter = get_exporter(format_id)
    for asset in assets:
        path = tmp_path / f"{asset.id.replace('/', '_')}{FORMATS[format_id]}"
        exporter.write(asset, path, fps=30.0)
        back = convert_file(SourceFile(path=path, dataset="x", explicit=True), levelling=False)
        assert back.format_id == format_id, back.reason
        a, b = asset.trajectory, back.assets[0].trajectory
        assert b.num_frames == a.num_frames and b.fps == a.fps
        assert np.abs(np.asarray(b.joint_pos) - np.asarray(a.joint_pos)).max() < TOL
        assert np.abs(np.asarray(b.root_pos) - np.asarray(a.root_pos)).max() < TOL
        assert _angle(b.root_quat_wxyz(), a.root_quat_wxyz()).max() < TOL


def _mujoco_pass(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray):
    """Independent FK: xpos, xquat by mj_kinematics; body origin velocities by mj_jacBody @ qvel."""
    d = mujoco.MjData(model)
    T, nb = qpos.shape[0], model.nbody - 1
    pos, quat, lin, ang = (np.empty((T, nb, k)) for k in (3, 4, 3, 3))
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for t in range(T):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        pos[t], quat[t] = d.xpos[1:], d.xquat[1:]
        for b in range(1, model.nbody):
            mujoco.mj_jacBody(model, d, jp, jr, b)
            lin[t, b - 1], ang[t, b - 1] = jp @ qvel[t], jr @ qvel[t]
    return pos, quat, lin, ang


@pytest.mark.slow
@pytest.mark.parametrize("format_id", ["beyondmimic-npz", "holosoma-npz"])
def test_body_states_agree_with_an_independent_mujoco_pass(format_id, assets, model_path, tmp_path):
    model = mujoco.MjModel.from_xml_path(str(model_path))  # the full model, meshes and all
    model_bodies = [model.body(b).name for b in range(1, model.nbody)]
    exporter = get_exporter(format_id)
    for asset in assets[1:]:  # the TWIST2 walk and the GMT squat
        path = tmp_path / f"{asset.id.replace('/', '_')}.npz"
        exporter.write(asset, path, fps=50.0)
        d = np.load(path, allow_pickle=False)
        if format_id == "holosoma-npz":
            assert list(d["body_names"]) == ["world", *model_bodies]
            assert list(d["joint_names"]) == [model.joint(j).name for j in range(1, model.njnt)]
            qpos = d["joint_pos"].astype(np.float64)
            root_lin, root_ang = d["joint_vel"][:, :3], d["joint_vel"][:, 3:6]
            joint_vel = d["joint_vel"][:, 6:]
            body = slice(1, None)  # after 'world'
        else:
            qpos = np.concatenate([d["body_pos_w"][:, 0], d["body_quat_w"][:, 0], d["joint_pos"]], axis=1)
            root_lin, root_ang = d["body_lin_vel_w"][:, 0], d["body_ang_vel_w"][:, 0]
            joint_vel = d["joint_vel"]
            body = slice(None)
        qpos = qpos.astype(np.float64)
        qvel = np.concatenate([root_lin, quat_rotate_inverse(qpos[:, 3:7], root_ang.astype(np.float64)),
                               joint_vel], axis=1).astype(np.float64)
        pos, quat, lin, ang = _mujoco_pass(model, qpos, qvel)
        assert np.abs(d["body_pos_w"][:, body] - pos).max() < TOL
        assert _angle(d["body_quat_w"][:, body].astype(np.float64), quat).max() < TOL
        scale = max(1.0, float(np.abs(lin).max()), float(np.abs(ang).max()))
        assert np.abs(d["body_lin_vel_w"][:, body] - lin).max() < TOL * scale
        assert np.abs(d["body_ang_vel_w"][:, body] - ang).max() < TOL * scale
        # and the root's own velocity is the asset's, re-derived at 50 Hz
        tr = asset.trajectory
        times = target_times(tr.num_frames, tr.fps, 50.0)
        root = resample_linear(np.asarray(tr.root_pos, float), tr.fps, times)
        assert np.abs(root_lin - np.gradient(root, 1 / 50.0, axis=0)).max() < TOL * scale


def test_gmr_local_body_positions_are_in_the_pelvis_frame(assets, model_path, tmp_path):
    model = mujoco.MjModel.from_xml_path(str(model_path))
    asset = assets[1]
    path = tmp_path / "walk.pkl"
    get_exporter("gmr-pkl").write(asset, path, fps=30.0)
    with open(path, "rb") as fh:
        doc = pickle.load(fh)
    assert doc["link_body_list"] == [model.body(b).name for b in range(1, model.nbody)]
    d = mujoco.MjData(model)
    for t in (0, 100, doc["dof_pos"].shape[0] - 1):
        rot = np.concatenate([doc["root_rot"][t, 3:], doc["root_rot"][t, :3]])
        d.qpos[:] = np.concatenate([doc["root_pos"][t], rot, doc["dof_pos"][t]])
        mujoco.mj_kinematics(model, d)
        local = quat_rotate_inverse(np.broadcast_to(rot, (model.nbody - 1, 4)), d.xpos[1:] - doc["root_pos"][t])
        assert np.abs(doc["local_body_pos"][t] - local).max() < TOL


def test_take_your_composed_sequence_to_mjlab(shared_motions, tmp_path, capsys):
    """The example of docs/convert.md: convert, compose, export for mjlab; the NPZ loads with NumPy as mjlab expects."""
    lib = tmp_path / "lib.skm-lib"
    assert main(["convert", str(shared_motions / "gmt/motions/walk_stand.pkl"),
                 str(shared_motions / "gmt/motions/squat.pkl"), "-o", str(lib)]) == 0
    assert main(["library", "add-standing", str(lib)]) == 0
    seq = tmp_path / "walk_squat.skm.zip"
    assert main(["compose", "walk, then squat", "-L", str(lib), "-o", str(seq)]) == 0
    out = tmp_path / "walk_squat.npz"
    capsys.readouterr()
    assert main(["export", str(seq), "--format", "beyondmimic-npz", "-o", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)  # exactly one JSON document
    assert report["format"] == "beyondmimic-npz" and report["fps"] == 50.0
    assert [f["path"] for f in report["exported"]] == [str(out)]
    assert any("contacts" in d for d in report["not_carried"])

    from skillmotion_io.io import read_asset

    composed = read_asset(seq)
    assert composed.semantic.provenance.source_kind == "composed"
    T = int(np.floor(composed.trajectory.duration_s * 50 + 1e-9)) + 1
    motion = np.load(out)
    assert set(motion.files) == NPZ_KEYS
    assert motion["fps"].shape == (1,) and float(motion["fps"][0]) == 50.0
    shapes = {k: motion[k].shape for k in motion.files}
    assert shapes == {"fps": (1,), "joint_pos": (T, 29), "joint_vel": (T, 29), "body_pos_w": (T, 30, 3),
                      "body_quat_w": (T, 30, 4), "body_lin_vel_w": (T, 30, 3), "body_ang_vel_w": (T, 30, 3)}
    assert all(motion[k].dtype == np.float32 for k in NPZ_KEYS - {"fps"})
    assert np.allclose(np.linalg.norm(motion["body_quat_w"], axis=-1), 1.0, atol=1e-5)
    # the pelvis is body 0 and sits where the composed reference puts it
    q, pos, _ = _at(composed, 50.0)
    assert np.abs(motion["body_pos_w"][:, 0] - pos).max() < TOL and np.abs(motion["joint_pos"] - q).max() < TOL


def test_a_library_exports_into_a_directory_skipping_quarantined(assets, tmp_path, capsys):
    lib = tmp_path / "lib.skm-lib"
    bad = assets[2].replace(id="gmt/bad.pkl", execution=replace(
        assets[2].execution, admission=Admission(status="quarantined", reasons=("test",))))
    with Library(lib, mode="a") as store:
        store.add_many([*assets, bad])
    out = tmp_path / "out"
    capsys.readouterr()
    assert main(["export", str(lib), "--format", "unitree-csv", "-o", str(out), "--fps", "60", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert sorted(f["id"] for f in report["exported"]) == sorted(a.id for a in assets)
    assert report["skipped"] == [{"id": "gmt/bad.pkl", "reason": "quarantined (--include-quarantined exports it)"}]
    for a in assets:
        csv = out / relative_name(a.id, ".csv")
        assert csv.is_file() and json.loads(csv.with_suffix(".json").read_text())["fps"] == 60.0
    # one id from the library, by --library
    single = tmp_path / "one.pkl"
    assert main(["export", assets[1].id, "--library", str(lib), "--format", "gmr-pkl", "-o", str(single)]) == 0
    assert single.is_file()
    # --select narrows a library export
    capsys.readouterr()
    assert main(["export", str(lib), "--format", "holosoma-npz", "-o", str(tmp_path / "sel"), "--select", "gmt/*",
                 "--include-quarantined", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert sorted(f["id"] for f in report["exported"]) == ["gmt/bad.pkl", "gmt/squat.pkl"]


def test_errors_are_one_line_with_a_code(assets, tmp_path, capsys):
    src = tmp_path / "walk.skm.zip"
    write_asset(assets[1], src)
    cases = [
        (["--format", "bvh", "-o", str(tmp_path / "x.bvh")], 2, "SKM000"),  # unknown format
        (["--format", "unitree-csv", "-o", str(tmp_path / "x.csv"), "--fps", "50"], 2, "SKM000"),  # a rate it has not
        (["--format", "beyondmimic-npz", "-o", str(tmp_path / "x.csv")], 2, "SKM000"),  # not the format's suffix
    ]
    for argv, code, skm in cases:
        capsys.readouterr()
        assert main(["export", str(src), *argv]) == code
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and skm in err[0], err
    capsys.readouterr()
    assert main(["export", str(tmp_path / "missing.skm.zip"), "--format", "gmr-pkl", "-o",
                 str(tmp_path / "m.pkl")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not list(tmp_path.glob("x.*"))


def test_a_failed_write_leaves_neither_file_nor_temporary(assets, tmp_path, monkeypatch):
    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    out = tmp_path / "m.npz"
    with pytest.raises(OSError):
        get_exporter("beyondmimic-npz").write(assets[2], out, fps=50.0)
    assert list(tmp_path.iterdir()) == []


def test_an_asset_of_another_robot_is_refused_with_a_code(assets, tmp_path):
    from skillmotion_io.core.errors import ConversionError

    other = assets[2].replace(execution=replace(assets[2].execution, embodiment="unitree_g1_23dof"))
    with pytest.raises(ConversionError) as info:
        get_exporter("beyondmimic-npz").write(other, tmp_path / "m.npz", fps=50.0)
    assert info.value.code == "SKM701"


def test_unitree_csv_round_trips_through_a_folder_with_its_sidecars(assets, tmp_path, capsys):
    """The exporter's sidecar NAME.json is the CSV's companion: a directory walk, with or without --format,
    reads the rate and the label from it and does not convert it as a source of its own."""
    out = tmp_path / "csv"
    src = tmp_path / "src.skm.zarr"
    write_asset(assets[0], src)
    assert main(["export", str(src), "--format", "unitree-csv", "-o", str(out / "clip.csv")]) == 0
    side = json.loads((out / "clip.json").read_text())
    assert side["label"] == assets[0].semantic.label and side["fps"] == 30.0
    for extra in ([], ["--format", "unitree-csv"]):
        lib = tmp_path / f"lib{len(extra)}.skm-lib"
        capsys.readouterr()
        assert main(["convert", str(out), "-o", str(lib), *extra, "--json"]) == 0
        report = json.loads(capsys.readouterr().out)
        assert not report["failed"] and not report["skipped"], report
        with Library(lib) as back:
            (only,) = back.ids()
            assert back.get(only).semantic.label == assets[0].semantic.label
