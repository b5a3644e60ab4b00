import numpy as np

from skillmotion_io.model import (
    Admission,
    BoundaryPair,
    Evidence,
    ExecutionDescriptor,
    SemanticDescriptor,
    SkillAsset,
)
from skillmotion_io.model.trajectory import content_sha256
from skillmotion_io.validation import validate_asset


def test_metadata_round_trip(wave):
    meta = wave.to_metadata()
    again = SkillAsset.from_parts(meta, wave.trajectory.arrays())
    assert again.to_metadata() == meta
    assert SemanticDescriptor.from_dict(meta["semantic"]).to_dict() == meta["semantic"]
    assert BoundaryPair.from_dict(meta["boundary"]).to_dict() == meta["boundary"]
    assert ExecutionDescriptor.from_dict(meta["execution"]).to_dict() == meta["execution"]


def test_evidence_round_trip_with_numpy_values():
    ev = Evidence(check="joint_limits", result="pass", tool="skillmotion", tool_version="0.1.0",
                  time="2026-01-01T00:00:00Z", measured={"max": np.float32(0.5), "nan": float("nan")})
    d = Admission(status="admitted", evidence=(ev,)).to_dict()
    assert d["evidence"][0]["measured"] == {"max": 0.5, "nan": None}  # JSON-safe: no numpy, no NaN
    assert Admission.from_dict(d).to_dict() == d


def test_checksum_depends_on_values_dtype_and_shape(wave):
    arrays = dict(wave.trajectory.arrays())
    base = content_sha256(arrays)
    assert base == wave.trajectory.content_sha256()
    changed = dict(arrays, contacts=arrays["contacts"] * 0.5)
    assert content_sha256(changed) != base
    as32 = {k: v.astype(np.float32) for k, v in arrays.items()}
    assert content_sha256(as32) != base


def test_boundaries_are_inside_the_clip_and_describe_it(walk):
    b = walk.boundary
    T = walk.trajectory.num_frames
    assert b.entry.window[0] == 0 and b.exit.window[1] == T
    assert all(b.entry.window[0] <= c < b.entry.window[1] for c in b.entry.candidates)
    assert b.exit.candidates[-1] == T - 1
    assert np.allclose(b.exit.profile.joint_pos, walk.trajectory.joint_pos[-1])
    assert b.entry.profile.root_height == walk.trajectory.root_pos[0, 2]


def test_generated_clips_are_valid_and_described(walk, wave):
    assert validate_asset(walk).findings == []
    assert validate_asset(wave).findings == []
    assert walk.semantic.attributes.motion_type == "locomotion"
    assert walk.semantic.attributes.direction == "forward"
    assert wave.semantic.attributes.motion_type == "stationary"
