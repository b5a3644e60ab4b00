"""Normalisation of converted clips onto the canonical embodiment and rate.

This is the part of the conversion pipeline every source shares: joint mapping by
name, resampling to 30 Hz, starting at the origin facing +x, derived velocities.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from skillmotion_io.converters.base import ConvertedClip, file_sha256, manifest_clip
from skillmotion_io.converters.resample import resample_linear, resample_quat, target_times
from skillmotion_io.core.errors import ConversionError
from skillmotion_io.embodiment_profiles import CANONICAL_PROFILE, get_profile
from skillmotion_io.kinematics import RobotKinematics
from skillmotion_io.model import CANONICAL_FPS, Provenance, SkillAsset, Trajectory
from skillmotion_io.model.execution import utc_now
from skillmotion_io.motion.build import make_asset, make_trajectory, rebuild_trajectory
from skillmotion_io.motion.framing import start_at_origin
from skillmotion_io.motion.glitches import find_edge_glitches
from skillmotion_io.motion.ground import fit_ground, infer_contacts


def map_joints(clip: ConvertedClip, profile_name: str = CANONICAL_PROFILE) -> tuple[np.ndarray, tuple[str, ...]]:
    """Joint positions in the profile's order; profile joints the source lacks are locked at 0."""
    profile = get_profile(profile_name)
    index = {name: i for i, name in enumerate(clip.joint_names)}
    unknown = [n for n in clip.joint_names if n not in profile.joint_names]
    if unknown:
        raise ConversionError(f"joints not in profile {profile_name}: {', '.join(unknown[:5])}",
                              path=clip.source_path, field="joint_names")
    q = np.zeros((clip.joint_pos.shape[0], profile.num_joints))
    locked = []
    for j, name in enumerate(profile.joint_names):
        if name in index:
            q[:, j] = clip.joint_pos[:, index[name]]
        else:
            locked.append(name)
    return q, tuple(locked)


# words in the field's file names that name a capture pipeline, a person or a take, not a skill
NOISE_WORDS = frozenset({
    "output", "motions", "motion", "raw", "tairantestbed", "smpl", "video", "filter", "amass", "level", "mj",
    "w", "obj", "sub", "yanjie", "stand", "short", "move", "b", "j", "k", "m", "tairan", "testbed",
})

# words that number a take, a trial or a performer when a number follows, attached ("subject1",
# "s02", "take2") or as the next word ("trial 3", "subject_1"); without a number they are kept
ID_WORDS = frozenset({
    "subject", "subj", "sub", "s", "take", "tk", "trial", "tr", "participant", "person", "performer", "actor",
    "p", "seq", "sequence", "rep", "clip", "version", "v", "id",
})

# words that join the words of a skill ("fall and get up"): kept inside a label, never an alias on
# their own, not counted towards the label's word limit and dropped at its ends
JOIN_WORDS = frozenset({"and", "or", "then", "the", "a", "an", "of", "to", "with"})

# singular motion words a plural in a file name is folded onto ("jumps" -> "jump", "airkicks" ->
# "airkick"); a plural whose singular is not one of these stays as it is ("sports", "stairs")
MOTION_WORDS = frozenset({
    "walk", "run", "jog", "sprint", "step", "sidestep", "march", "skip", "hop", "jump", "leap", "bounce",
    "kick", "punch", "chop", "strike", "jab", "hook", "block", "throw", "swing", "shoot", "dribble",
    "squat", "lunge", "crouch", "crawl", "roll", "flip", "cartwheel", "handstand", "pushup", "situp",
    "crunch", "stretch", "twist", "turn", "spin", "pivot", "bow", "nod", "wave", "clap", "salute", "point",
    "reach", "grab", "lift", "carry", "push", "pull", "climb", "sit", "kneel", "lie", "fall", "dance",
    "shuffle", "stomp", "wiggle", "shake", "slide", "skate", "swim", "fight", "fence", "box", "dodge",
})

LABEL_WORDS = 3  # at most this many words (join words not counted) make a label

GENERIC_CATEGORIES = frozenset({"bonus", "misc", "other", "extra"})


def singular(word: str) -> str:
    """``word`` with a plural ``s``/``es`` removed where the singular is a motion word.

    Only a word whose singular is in :data:`MOTION_WORDS`, or ends with one of at least four
    letters (a compound such as "airkicks"), is folded; words ending in "ss", "us" or "is"
    ("cross", "bus", "basis") never are, and no other word is guessed at.
    """
    if len(word) < 4 or not word.endswith("s") or word.endswith(("ss", "us", "is")):
        return word
    for cand in ((word[:-1], word[:-2]) if word.endswith("es") else (word[:-1],)):
        if cand in MOTION_WORDS or any(cand.endswith(m) for m in MOTION_WORDS if len(m) >= 4):
            return cand
    return word


def name_words(stem: str) -> list[str]:
    """The skill words of a file name, lower case and in order, each once.

    camelCase is split ("fallAndGetUp" -> fall and get up), numbers go (alone or at a word's end:
    "walk1", "003"), as do take and performer identifiers ("subject1", "sub3", "s02", "take2",
    "trial 3"), capture-pipeline words (:data:`NOISE_WORDS`) and plural ``s`` on motion words.
    """
    spaced = re.sub(r"([a-z])([A-Z])", r"\1 \2", stem)
    spaced = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1 \2", spaced)  # "DWGDance" -> DWG Dance
    spaced = re.sub(r"(\d)([A-Z])", r"\1 \2", spaced)  # "walk1Subject1" -> walk1 Subject1
    tokens = [t.lower() for t in re.split(r"[_\-\s.]+", spaced) if t]
    words: list[str] = []
    i = 0
    while i < len(tokens):
        token = tokens[i]
        i += 1
        m = re.fullmatch(r"([a-z]+)(\d+)", token)
        if m and m.group(1) in ID_WORDS:
            continue  # "subject1", "s02"
        if token in ID_WORDS and i < len(tokens) and tokens[i].isdigit():
            i += 1  # "trial 3", "subject_1"
            continue
        word = singular(re.sub(r"(?<=[a-z])\d+$", "", token))
        if word and not word.isdigit() and word not in NOISE_WORDS and word not in words:
            words.append(word)
    return words


def _label_words(words: list[str]) -> list[str]:
    """The first :data:`LABEL_WORDS` skill words with the join words between them."""
    out: list[str] = []
    content = 0
    for word in words:
        if word not in JOIN_WORDS:
            if content == LABEL_WORDS:
                break
            content += 1
        out.append(word)
    while out and out[0] in JOIN_WORDS:
        out.pop(0)
    while out and out[-1] in JOIN_WORDS:
        out.pop()
    return out


def _alias_word(word: str) -> bool:
    """Whether one word of a name is worth an alias of its own: not a join word, three letters or more."""
    return word not in JOIN_WORDS and len(word) >= 3


def label_from_name(stem: str, category: str | None = None) -> tuple[str, tuple[str, ...]]:
    """A label and aliases from a file name, e.g. ``J_Dance2_Salsa`` -> ``dance`` + ``salsa``, ``salsa dance``.

    ``walk1_subject1`` -> ``walk``, ``fallAndGetUp1_subject1`` -> ``fall and get up``, ``jumps1`` ->
    ``jump`` (see :func:`name_words`). A label of several words has each of them as an alias (join
    words and words under three letters excepted). With a dataset ``category`` (g1_moves' manifest) the category is the label and
    the remaining words become aliases. The name itself is the last alias where it differs from the
    label and fits the spec's 64 characters (the file name is always in provenance).
    """
    words = name_words(stem)
    own = (stem,) if len(stem) <= 64 else ()
    if category:
        label = category.lower()
        rest = [w for w in words if w != label]
        combined = [f"{' '.join(rest)} {label}"] if rest else []
        singles = [w for w in rest if _alias_word(w)]
        aliases = [a[:64] for a in [*singles, *combined, *own] if a.lower() != label]
        return label[:64], tuple(dict.fromkeys(aliases))
    label = " ".join(_label_words(words)) or "motion"
    plain = [w for w in words if w != label and _alias_word(w)] if len(words) > 1 else []
    return label[:64], tuple(dict.fromkeys(a for a in [*plain, *own] if a.lower() != label))


def dataset_category(path: Path) -> str | None:
    """The clip's category from a dataset manifest (``manifest.json`` with ``clips.NAME.category``)."""
    clip = manifest_clip(path)
    category = clip.get("category") if clip else None
    return None if category in GENERIC_CATEGORIES else category


def level_and_contacts(traj: Trajectory, kinematics: RobotKinematics,
                       source_contacts: np.ndarray | None = None) -> tuple[Trajectory, dict]:
    """The trajectory with its feet resting on z = 0 and contacts filled in, and what was done.

    Contacts the source recorded are kept (confidence 1); otherwise they are inferred
    from the levelled feet's height and speed.
    """
    fk = kinematics.collision_fk(traj)
    fit = fit_ground(fk, traj.fps)
    shift = np.zeros((traj.num_frames, 3))
    shift[:, 2] = -fit.offset_m
    if source_contacts is not None:
        contacts, confidence, how = source_contacts, np.ones_like(source_contacts), "source"
    else:
        contacts, confidence = infer_contacts(fk.shifted(-fit.offset_m), traj.fps)
        how = "inferred from forward kinematics (foot height and speed)"
    body_pos = None if traj.body_pos is None else np.asarray(traj.body_pos, dtype=np.float64) + shift[:, None, :]
    levelled = rebuild_trajectory(traj, root_pos=np.asarray(traj.root_pos, dtype=np.float64) + shift,
                                  body_pos=body_pos, contacts=contacts, contact_confidence=confidence)
    return levelled, {"ground_levelling": fit.to_dict(), "contacts": how}


def normalize_clip(clip: ConvertedClip, *, dataset: str, licence: str | None, converter: str,
                   converter_version: str, label: str | None = None, aliases: tuple[str, ...] = (),
                   asset_id: str | None = None, target_fps: float = CANONICAL_FPS,
                   kinematics: RobotKinematics | None = None) -> SkillAsset:
    """One converted clip as a canonical asset (not yet admitted).

    With ``kinematics`` the clip is levelled onto the floor and its contacts inferred;
    without, the source's height is kept and contacts are unknown (confidence 0),
    which provenance records.
    """
    q_src, locked = map_joints(clip)
    trim = find_edge_glitches(q_src, clip.root_pos)
    if trim.trimmed:
        keep = slice(trim.start, trim.stop)
        clip = replace(clip, joint_pos=clip.joint_pos[keep], root_pos=clip.root_pos[keep],
                       root_quat_wxyz=clip.root_quat_wxyz[keep],
                       body_pos=None if clip.body_pos is None else clip.body_pos[keep],
                       body_quat_wxyz=None if clip.body_quat_wxyz is None else clip.body_quat_wxyz[keep])
        q_src = q_src[keep]
    times = target_times(q_src.shape[0], clip.fps, target_fps)
    q = resample_linear(q_src, clip.fps, times)
    pos = resample_linear(clip.root_pos, clip.fps, times)
    quat = resample_quat(clip.root_quat_wxyz, clip.fps, times)
    has_bodies = clip.body_pos is not None and clip.body_quat_wxyz is not None
    # start at the origin facing +x; the removed offset stays in provenance
    framed = start_at_origin(
        pos, quat,
        resample_linear(clip.body_pos, clip.fps, times) if has_bodies else None,  # type: ignore[arg-type]
        resample_quat(clip.body_quat_wxyz, clip.fps, times) if has_bodies else None)  # type: ignore[arg-type]
    traj = make_trajectory(fps=target_fps, joint_names=get_profile(CANONICAL_PROFILE).joint_names,
                           joint_pos=q, root_pos=framed.root_pos, root_quat_wxyz=framed.root_quat_wxyz,
                           body_names=clip.body_names, body_pos=framed.body_pos,
                           body_quat_wxyz=framed.body_quat_wxyz,
                           contacts=None if clip.contacts is None else _resampled_contacts(clip.contacts, clip.fps, times),
                           contact_confidence=None if clip.contacts is None else np.ones((times.shape[0], 2)))
    ground_facts: dict = {"ground_levelling": None, "contacts": "source" if clip.contacts is not None else "unknown"}
    if kinematics is not None:
        traj, ground_facts = level_and_contacts(
            traj, kinematics, None if clip.contacts is None else np.asarray(traj.contacts, dtype=np.float64))
    stem = clip.source_path.stem
    clip_name = clip.name if clip.name and clip.name != stem else None
    auto_label, auto_aliases = (clip.label, clip.aliases) if clip.label else \
        label_from_name(clip_name or stem, dataset_category(clip.source_path))
    prov = Provenance(
        source_kind="motion_library", converter=converter, converter_version=converter_version, dataset=dataset,
        original_file=clip.source_path.name, original_sha256=file_sha256(clip.source_path), licence=licence,
        created=utc_now(), source_fps=clip.fps, source_frame_range=(trim.start, trim.start + q_src.shape[0]),
        details={"edge_glitches_trimmed": list(trim.reasons), "removed_planar_offset_m": framed.removed_offset.tolist(),
                 "removed_heading_rad": framed.removed_heading,
                 "locked_joints_reason": "absent in the source" if locked else None, **ground_facts,
                 **clip.facts},
    )
    default_id = f"{dataset}/{clip.source_path.name}" + (f"/{clip_name}" if clip_name else "")
    return make_asset(asset_id=asset_id or default_id, trajectory=traj,
                      label=label or auto_label, aliases=aliases or auto_aliases, provenance=prov,
                      locked_joints=locked)


def _resampled_contacts(contacts: np.ndarray, fps: float, times: np.ndarray) -> np.ndarray:
    """Source contacts at the target times: linear interpolation, rounded back to 0/1 at 0.5."""
    return (resample_linear(np.asarray(contacts, dtype=np.float64), fps, times) >= 0.5).astype(np.float64)
