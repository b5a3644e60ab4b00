"""Hypothesis strategies that generate valid SkillMotion trajectories and assets.

**hypothesis is a development dependency** (the ``dev`` extra, ``pip install skillmotion[dev]``),
not a dependency of the package: this is the only module that imports it, and nothing else in
``skillmotion_io`` imports this module. Use it from tests, as zarr-python's
``zarr.testing.strategies``::

    from hypothesis import given
    from skillmotion_io.testing.strategies import assets

    @given(assets())
    def test_my_reader(asset): ...

Every asset drawn here passes :func:`skillmotion_io.validation.validate_asset` (errors; warnings
such as a non-canonical frame rate or a joint above its velocity limit are allowed). Assets are
built the way converters build them, through :func:`skillmotion_io.motion.build.make_trajectory` and
:func:`skillmotion_io.motion.build.make_asset`, so velocities, boundaries, attributes and the content
checksum are derived, never drawn. The structure (profile, length, rate, dtype, which optional
parts are present, labels, provenance) is drawn by hypothesis and shrinks; the per-frame values
come from a numpy generator seeded by a drawn integer: smooth random walks within the profile's
joint limits (optionally pinned to a limit), a root path, unit root quaternions, contacts and
confidences in [0, 1] with the exact ends 0 and 1 included.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import strategies as st

from skillmotion_io import rotations
from skillmotion_io.embodiment_profiles import get_profile
from skillmotion_io.model import Provenance, SkillAsset, Trajectory
from skillmotion_io.model.composition import Composition, CompositionBoundary, CompositionSegment
from skillmotion_io.motion.build import make_asset, make_trajectory
from skillmotion_io.version import LIBRARY_VERSION

PROFILES = ("unitree_g1_29dof", "unitree_g1_23dof")
FPS_VALUES = (10.0, 25.0, 29.88, 30.0, 50.0, 60.0)
DTYPES = ("float32", "float64")
MIN_FRAMES, MAX_FRAMES = 2, 40

# semantic.schema.json: label ^[a-z0-9][a-z0-9 _-]{0,63}$, aliases 1-64 characters, unique
LABEL_FIRST = "abcdefghijklmnopqrstuvwxyz0123456789"
LABEL_REST = LABEL_FIRST + " _-"
# common.schema.json: identifier ^[A-Za-z0-9][A-Za-z0-9._:/#+-]{0,255}$
ID_FIRST = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789"
ID_REST = ID_FIRST + "._:/#+-"

__all__ = ["DTYPES", "FPS_VALUES", "MAX_FRAMES", "MIN_FRAMES", "PROFILES", "aliases", "asset_ids", "assets",
           "compositions", "labels", "provenances", "trajectories"]


def labels() -> st.SearchStrategy[str]:
    """Skill labels matching the spec's pattern (up to its 64 characters)."""
    return st.builds(lambda a, b: a + b, st.sampled_from(LABEL_FIRST), st.text(LABEL_REST, max_size=63))


def aliases(max_count: int = 4) -> st.SearchStrategy[tuple[str, ...]]:
    """Unique aliases of 1-64 characters: any text, unicode included (no surrogates)."""
    return st.lists(st.text(min_size=1, max_size=64), max_size=max_count, unique=True).map(tuple)


def asset_ids(max_size: int = 80) -> st.SearchStrategy[str]:
    """Identifiers matching the spec's pattern, with '/', ':' and '#' as library ids use them."""
    return st.builds(lambda a, b: a + b, st.sampled_from(ID_FIRST), st.text(ID_REST, max_size=max_size - 1))


def _unit_quaternions(rng: np.random.Generator, T: int, max_rate: float, fps: float) -> np.ndarray:
    """A w,x,y,z path from a random start turning at a random rate of at most ``max_rate`` rad/s."""
    q0 = rng.standard_normal(4)
    q0 /= np.linalg.norm(q0)
    out = np.empty((T, 4))
    out[0] = q0
    for t in range(1, T):
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0.0, max_rate) / fps
        step = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
        out[t] = rotations.quat_normalize(rotations.quat_mul(step, out[t - 1]))
    return out


def _unit_interval(rng: np.random.Generator, T: int, mode: str) -> np.ndarray:
    if mode == "binary":
        return rng.integers(0, 2, size=(T, 2)).astype(np.float64)
    if mode == "ends":  # exactly 0 and 1 mixed with interior values
        return rng.choice(np.array([0.0, 1.0, 0.5, rng.uniform()]), size=(T, 2))
    return rng.uniform(0.0, 1.0, size=(T, 2))


def _profile_name(draw: st.DrawFn, profile_name: str | st.SearchStrategy[str] | None) -> str:
    """The embodiment profile a strategy draws for: the 29-DoF G1 by default, a name, or one drawn."""
    if profile_name is None:
        return "unitree_g1_29dof"
    return profile_name if isinstance(profile_name, str) else draw(profile_name)


@st.composite
def trajectories(draw: st.DrawFn, *, profile_name: str | st.SearchStrategy[str] | None = None,
                 min_frames: int = MIN_FRAMES, max_frames: int = MAX_FRAMES,
                 fps: st.SearchStrategy[float] | None = None,
                 dtype: st.SearchStrategy[str] | None = None,
                 with_bodies: st.SearchStrategy[bool] | None = None) -> Trajectory:
    """A valid trajectory for an embodiment profile (29-DoF G1 unless ``profile_name`` says otherwise).

    ``profile_name`` may be a strategy (e.g. ``st.sampled_from(PROFILES)``); the other keyword
    arguments override the drawn rate, dtype and whether body arrays are present.
    """
    name = _profile_name(draw, profile_name)
    profile = get_profile(name)
    T = draw(st.integers(min_frames, max_frames))
    rate = draw(fps if fps is not None else st.sampled_from(FPS_VALUES))
    cast = draw(dtype if dtype is not None else st.sampled_from(DTYPES))
    seed = draw(st.integers(0, 2**32 - 1))
    amplitude = draw(st.sampled_from((0.0, 0.1, 0.5, 0.9)))  # fraction of the velocity limit per step
    pinned = draw(st.sampled_from(("none", "lower", "upper")))
    contact_mode = draw(st.sampled_from(("unknown", "binary", "ends", "uniform")))
    bodies = draw(with_bodies if with_bodies is not None else st.booleans())
    rng = np.random.default_rng(seed)

    lower, upper = profile.lower, profile.upper
    vmax = np.where(np.isfinite(profile.velocity_limits), profile.velocity_limits, 10.0)
    q = np.empty((T, profile.num_joints))
    q[0] = rng.uniform(lower, upper)
    for t in range(1, T):
        q[t] = np.clip(q[t - 1] + rng.uniform(-1, 1, profile.num_joints) * amplitude * vmax / rate, lower, upper)
    if pinned != "none":  # some joints held exactly at a limit for the whole clip
        held = rng.random(profile.num_joints) < 0.3
        q[:, held] = (lower if pinned == "lower" else upper)[held]

    root = np.empty((T, 3))
    root[0] = [rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(0.3, 1.0)]
    root[1:] = root[0] + np.cumsum(rng.uniform(-1.5, 1.5, (T - 1, 3)) / rate, axis=0)
    quat = _unit_quaternions(rng, T, max_rate=3.0, fps=rate)

    if contact_mode == "unknown":
        contacts = confidence = None
    else:
        contacts = _unit_interval(rng, T, contact_mode)
        confidence = _unit_interval(rng, T, draw(st.sampled_from(("binary", "ends", "uniform"))))

    body_names = body_pos = body_quat = None
    if bodies:
        available = profile.body_names or ("pelvis", "left_ankle_roll_link", "right_ankle_roll_link")
        count = draw(st.integers(1, min(4, len(available))))
        body_names = tuple(available[:count])
        body_pos = root[:, None, :] + rng.uniform(-0.8, 0.8, (T, count, 3))
        body_quat = np.stack([_unit_quaternions(rng, T, max_rate=5.0, fps=rate) for _ in range(count)], axis=1)

    return make_trajectory(fps=rate, joint_names=profile.joint_names, joint_pos=q, root_pos=root,
                           root_quat_wxyz=quat, contacts=contacts, contact_confidence=confidence,
                           body_names=body_names, body_pos=body_pos, body_quat_wxyz=body_quat, dtype=cast)


@st.composite
def compositions(draw: st.DrawFn, num_frames: int) -> Composition:
    """A composition table over ``num_frames`` frames: 1-4 segments covering them, a boundary per skill pair."""
    cuts = sorted(draw(st.sets(st.integers(1, num_frames - 1), max_size=min(3, num_frames - 1))))
    edges = [0, *cuts, num_frames]
    segments: list[CompositionSegment] = []
    for i, (start, end) in enumerate(zip(edges[:-1], edges[1:])):
        kind = "skill" if i % 2 == 0 else draw(st.sampled_from(("seam", "bridge", "blend")))
        asset_id = draw(st.one_of(st.none(), asset_ids(40))) if kind in ("skill", "bridge") else None
        source = (0, end - start) if asset_id is not None and draw(st.booleans()) else None
        segments.append(CompositionSegment(name=draw(labels()), kind=kind, start_frame=start, end_frame=end,
                                           asset_id=asset_id, source_frames=source))
    skills = [s for s in segments if s.kind == "skill"]
    finite = st.floats(0.0, 10.0, allow_nan=False)
    boundaries = []
    for i, (a, b) in enumerate(zip(skills[:-1], skills[1:])):
        scored = draw(st.booleans())
        verified = draw(st.booleans())
        boundaries.append(CompositionBoundary(
            index=i, from_asset=a.asset_id or a.name, to_asset=b.asset_id or b.name, d=draw(finite),
            terms={k: draw(finite) for k in ("q", "qd", "h", "v", "c")},
            decision=draw(st.sampled_from(("seam", "bridge", "direct", "hermite", "blend"))),
            seam_s=draw(finite), exit_frame=a.end_frame - 1, entry_frame=b.start_frame,
            rejected=tuple(draw(st.lists(st.text(max_size=20), max_size=2))),
            score=draw(finite) if scored else None,
            evidence={"fall": draw(finite)} if scored else {},
            tracker=draw(st.one_of(st.none(), st.sampled_from(("twist2", "holosoma")))),
            warnings=tuple(draw(st.lists(st.text(max_size=20), max_size=2))),
            verification={"tried": 3, "survived": 2, "chosen": 0, "wall_s": draw(finite)} if verified else None))
    return Composition(method=draw(st.sampled_from(("choreo", "nearest", "blend"))),
                       plan=tuple(s.name for s in skills), segments=tuple(segments),
                       boundaries=tuple(boundaries),
                       instruction=draw(st.one_of(st.none(), st.text(max_size=40))),
                       config=draw(st.dictionaries(st.sampled_from(("seam_s", "verify", "window_s")),
                                                   st.integers(0, 10), max_size=2)))


_json_scalars = st.one_of(st.none(), st.booleans(), st.integers(-(2**53), 2**53),
                          st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=20))


@st.composite
def provenances(draw: st.DrawFn, num_frames: int, *, composed: bool | None = None) -> Provenance:
    """Provenance of a converted, generated or composed skill (``composed``: force or forbid a composition)."""
    is_composed = draw(st.booleans()) if composed is None else composed
    kind = "composed" if is_composed else draw(st.sampled_from(("motion_library", "rl_policy", "generative",
                                                                 "synthetic")))
    composition = draw(compositions(num_frames)) if is_composed else None
    parents: tuple[str, ...] = ()
    if composition is not None:
        parents = tuple(dict.fromkeys(s.asset_id for s in composition.segments if s.asset_id))
    optional = st.one_of(st.none(), st.text(min_size=1, max_size=30))
    sha = st.one_of(st.none(), st.text("0123456789abcdef", min_size=64, max_size=64))
    start = draw(st.integers(0, 1000))
    return Provenance(
        source_kind=kind, converter=draw(st.sampled_from(("skillmotion.unitree-csv", "skillmotion.compose",
                                                           "skillmotion.synthetic"))),
        converter_version=LIBRARY_VERSION, dataset=draw(optional), original_file=draw(optional),
        original_sha256=draw(sha), licence=draw(st.one_of(st.none(), st.sampled_from(("CC0-1.0", "CC-BY-4.0")))),
        created=draw(st.one_of(st.none(), st.just("2026-01-01T00:00:00Z"), st.just("2025-06-30T12:34:56.5+02:00"))),
        source_frame_range=draw(st.one_of(st.none(), st.just((start, start + num_frames)))),
        source_fps=draw(st.one_of(st.none(), st.sampled_from(FPS_VALUES))), parents=parents,
        details=draw(st.dictionaries(st.text(min_size=1, max_size=10), _json_scalars, max_size=3)),
        composition=composition)


@st.composite
def assets(draw: st.DrawFn, *, profile_name: str | st.SearchStrategy[str] | None = None,
           trajectory: st.SearchStrategy[Trajectory] | None = None, composed: bool | None = None) -> SkillAsset:
    """A valid asset: a trajectory from :func:`trajectories`, labels, aliases, tags and provenance.

    ``profile_name`` as for :func:`trajectories` (``st.sampled_from(PROFILES)`` covers both G1
    profiles); a ``trajectory`` strategy given must draw joints of that profile. ``composed``
    forces (True) or forbids (False) a composition table in the provenance.
    """
    name = _profile_name(draw, profile_name)
    traj = draw(trajectory if trajectory is not None else trajectories(profile_name=name))
    prov = draw(provenances(traj.num_frames, composed=composed))
    tags = tuple(draw(st.lists(labels(), max_size=3, unique=True)))
    meta: dict[str, Any] = dict(asset_id=draw(asset_ids()), trajectory=traj, label=draw(labels()),
                                provenance=prov, aliases=draw(aliases()), embodiment=name, tags=tags)
    return make_asset(**meta)
