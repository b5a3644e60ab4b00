"""Generated motion as SkillMotion assets (skillmotion_sources.generative): the committed diffusion model and
any other generator go through the same adapter and admission gate.

Sampling is onnxruntime + numpy (no torch, no training): 4 motions take well under a second.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.ingest.admission import admit
from skillmotion_io.library.store import Library
from skillmotion_io.validation.validator import validate_asset
from skillmotion_sources.generative import (
    CARD_FILE,
    DEFAULT_MODEL_DIR,
    DiffusionGenerator,
    GeneratedMotion,
    GeneratorInfo,
    as_generator,
    convert_generated,
    decode_motion,
    encode_motion,
    file_sha256,
    generate_assets,
    mirror_features,
    to_asset,
    trajectory_features,
)

PROFILE = get_profile("unitree_g1_29dof")
SHA256 = re.compile(r"^[0-9a-f]{64}$")


@pytest.fixture(scope="module")
def model() -> DiffusionGenerator:
    return DiffusionGenerator()


@pytest.fixture(scope="module")
def two_labels(model) -> list[str]:
    return list(model.labels[:2])


def sine_generator(label: str, n: int, seed: int) -> list[dict]:
    """A stand-in generative model: the home pose with a seeded arm wave, standing still."""
    rng = np.random.default_rng(seed)
    t = np.arange(60) / 30.0
    out = []
    for _ in range(n):
        q = np.tile(PROFILE.default_pose, (60, 1))
        j = PROFILE.joint_names.index("right_shoulder_roll_joint")
        q[:, j] += -0.6 * (1 - np.cos(2 * np.pi * 0.5 * t)) * (0.8 + 0.4 * rng.random())
        root = np.tile([0.0, 0.0, 0.8], (60, 1))
        out.append({"joint_pos": q, "root_pos": root, "details": {"wave_hz": 0.5}})
    return out


def test_the_committed_model_and_its_card_are_complete(model):
    card = json.loads((DEFAULT_MODEL_DIR / CARD_FILE).read_text())
    assert SHA256.match(card["data"]["assets_sha256"]) and SHA256.match(card["data"]["windows_sha256"])
    assert isinstance(card["training"]["seed"], int)
    assert card["training"]["command"].startswith("python -m skillmotion_sources.generative.train ")
    assert card["training"]["stopped_by"] == "steps"  # a time-capped run would not be reproducible
    assert card["training"]["final_loss"] > 0 and card["training"]["wall_time_s"] > 0
    assert card["files"]["onnx_sha256"] == file_sha256(model.onnx_path)
    assert card["model"]["parameters"] > 100_000
    assert len(card["normalisation"]["mean"]) == len(card["normalisation"]["std"]) == 35
    assert 6 <= len(model.labels) <= 12 and card["unconditional_index"] == len(model.labels)
    assert card["window"] == {"frames": 60, "fps": 30.0, "stride": 10}
    size = sum(p.stat().st_size for p in DEFAULT_MODEL_DIR.iterdir())
    assert size < 3.2e6


def test_sampling_is_seeded_shaped_finite_and_mostly_within_limits(model, two_labels):
    first = {lab: model(lab, 2, seed=7) for lab in two_labels}
    again = {lab: model(lab, 2, seed=7) for lab in two_labels}
    other = model(two_labels[0], 2, seed=8)
    for lab in two_labels:
        for a, b in zip(first[lab], again[lab]):
            assert np.array_equal(a.joint_pos, b.joint_pos) and np.array_equal(a.root_pos, b.root_pos)
    assert not np.allclose(first[two_labels[0]][0].joint_pos, other[0].joint_pos)
    assert not np.allclose(first[two_labels[0]][0].joint_pos, first[two_labels[1]][0].joint_pos)
    # motion i depends on (label, seed, i), not on how many were drawn
    assert np.array_equal(model(two_labels[0], 1, seed=7)[0].joint_pos, first[two_labels[0]][0].joint_pos)
    q = np.stack([m.joint_pos for ms in first.values() for m in ms])
    for ms in first.values():
        for m in ms:
            assert m.joint_pos.shape == (60, 29) and m.root_pos.shape == (60, 3) and m.root_quat_wxyz.shape == (60, 4)
            assert np.isfinite(m.joint_pos).all() and np.isfinite(m.root_pos).all()
            assert np.allclose(m.root_pos[0, :2], 0.0)  # integrated from the origin ...
            assert 0.4 < m.root_pos[:, 2].mean() < 1.1  # ... at a standing robot's pelvis height
    inside = (q >= PROFILE.lower - 0.05) & (q <= PROFILE.upper + 0.05)
    assert inside.mean() > 0.97


def test_the_representation_round_trips_and_mirrors(walk):
    traj = walk.trajectory
    f = trajectory_features(traj)
    q, pos, quat = decode_motion(f)
    assert np.allclose(q, traj.joint_pos) and np.allclose(pos, traj.root_pos - [*traj.root_pos[0, :2], 0.0])
    assert np.allclose(np.abs(np.sum(quat * traj.root_quat_wxyz(), axis=-1)), 1.0)
    assert np.allclose(encode_motion(q, pos, quat), f)
    assert np.allclose(mirror_features(mirror_features(f)), f)
    limits = np.stack([np.r_[PROFILE.lower, np.zeros(6)], np.r_[PROFILE.upper, np.zeros(6)]])
    mirrored = np.sort(mirror_features(limits), axis=0)
    assert np.allclose(mirrored[:, :29], limits[:, :29])  # the mirror of the joint box is the joint box


def test_generated_assets_are_valid_or_quarantined_with_reasons(model, two_labels):
    assets = generate_assets(model, two_labels, per_label=2, seed=3)
    assert len(assets) == 4 and len({a.id for a in assets}) == 4
    sha = file_sha256(model.onnx_path)
    for a in assets:
        prov = a.semantic.provenance
        assert prov.source_kind == "generative" and prov.converter == "skillmotion.generative"
        assert prov.dataset == "skillmotion-diffusion"
        assert prov.original_file == model.onnx_path.name and prov.original_sha256 == sha
        d = prov.details
        assert d["seed"] == 3 and d["label"] == a.semantic.label and d["model_card"] == model.card["id"]
        assert d["guidance"] == model.guidance and d["steps"] == model.steps and "ground_levelling" in d
        assert a.semantic.label in two_labels and a.trajectory.num_frames == 60
        gated = admit(a, motion=True)
        if validate_asset(a).is_valid():
            assert gated.status in ("admitted", "quarantined")  # quarantined only by the motion layer
        else:
            assert gated.status in ("repaired", "quarantined")
        if gated.status == "quarantined":
            assert gated.execution.admission.reasons


def test_a_custom_generator_goes_through_the_same_adapter(tmp_path):
    weights = tmp_path / "sine.bin"
    weights.write_bytes(b"not really a model")
    gen = as_generator(sine_generator, name="sine-wave", labels=("wave",), model_file=weights)
    assets = generate_assets(gen, per_label=2, seed=5)
    assert [a.semantic.label for a in assets] == ["wave", "wave"]
    for a in assets:
        assert validate_asset(a).is_valid()
        assert a.id.startswith("generative/sine-wave/wave/seed5-")
        prov = a.semantic.provenance
        assert prov.source_kind == "generative" and prov.original_file == "sine.bin"
        assert prov.original_sha256 == file_sha256(weights) and prov.details["wave_hz"] == 0.5
        assert admit(a, motion=True).status == "admitted"
        assert abs(a.trajectory.contacts.mean() - 1.0) < 1e-9  # both feet down, inferred after levelling
    assert not np.allclose(assets[0].trajectory.joint_pos, assets[1].trajectory.joint_pos)


def test_a_motion_in_another_joint_order_and_rate_is_made_canonical():
    names = tuple(reversed(PROFILE.joint_names))
    T = 101  # 2 s at 50 Hz
    q = np.tile(PROFILE.default_pose[::-1], (T, 1))
    motion = GeneratedMotion(joint_pos=q, root_pos=np.tile([0.0, 0.0, 0.8], (T, 1)), fps=50.0, joint_names=names)
    a = to_asset(motion, GeneratorInfo(name="other"), label="stand", seed=0, index=0)
    assert a.trajectory.fps == 30.0 and a.trajectory.num_frames == 61
    assert np.allclose(a.trajectory.joint_pos, PROFILE.default_pose)
    assert a.semantic.provenance.source_fps == 50.0 and validate_asset(a).is_valid()


def test_convert_generated_reports_what_the_library_holds(tmp_path, two_labels):
    lib_path = tmp_path / "gen.skm-lib"
    report = convert_generated(lib_path, per_label=2, seed=1, labels=two_labels)
    doc = report.to_dict()
    with Library(lib_path) as lib:
        statuses = [lib.entry(i).status for i in lib.ids()]
        assert len(lib) == doc["motions"] == 4
        assert all(lib.entry(i).metadata["semantic"]["provenance"]["source_kind"] == "generative"
                   for i in lib.ids())
    assert doc["admitted"] == statuses.count("admitted") and doc["repaired"] == statuses.count("repaired")
    assert doc["quarantined"] == statuses.count("quarantined") and doc["failed"] == 0
    assert sum(sum(c.values()) for c in doc["by_label"].values()) == 4
    assert sum(doc["reasons"].values()) >= doc["quarantined"]
    # ids are deterministic: a rerun replaces rather than adds
    convert_generated(lib_path, per_label=2, seed=1, labels=two_labels)
    with Library(lib_path) as lib:
        assert len(lib) == 4


def test_the_generate_command(tmp_path, two_labels, capsys):
    from skillmotion_io.cli.main import main

    lib_path = tmp_path / "cli.skm-lib"
    assert main(["generate", "-o", str(lib_path), "--labels", two_labels[0], "--per-label", "2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["motions"] == 2 and doc["admitted"] + doc["repaired"] + doc["quarantined"] == 2
    assert (lib_path / "generate_report.json").is_file()
    assert main(["generate", "-o", str(lib_path), "--labels", two_labels[0], "--per-label", "2"]) == 0
    out = capsys.readouterr().out
    assert "2 motions into" in out and two_labels[0] in out
    assert main(["generate", "-o", str(lib_path), "--labels", "no such skill"]) == 2


@pytest.mark.slow
def test_sampling_needs_no_torch():
    code = ("import sys; from skillmotion_sources.generative import DiffusionGenerator as D; g = D(); "
            "g(g.labels[0], 1, 0); assert 'torch' not in sys.modules, 'torch was imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.slow
def test_importing_the_generative_source_loads_neither_torch_nor_mujoco():
    code = ("import sys, skillmotion_sources.generative, skillmotion_sources.generative.train; "
            "loaded = [m for m in ('torch', 'mujoco') if m in sys.modules]; assert not loaded, loaded")
    subprocess.run([sys.executable, "-c", code], check=True)
