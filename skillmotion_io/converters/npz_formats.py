"""NPZ formats: BeyondMimic/mjlab, holosoma (qpos/qvel layout) and HDMI (with meta.json)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from skillmotion_io.converters.base import (
    ConvertedClip,
    SignedFormatConverter,
    check_finite,
    check_frames,
    conversion_error,
    joint_names_for_dof,
    npz_signature,
    require_keys,
    source_rate,
    unit_quaternions,
)
from skillmotion_io.embodiment_profiles import get_profile


def _load(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise conversion_error(path, f"not a readable NPZ archive: {exc}") from exc


def _keys(path: Path) -> set[str]:
    try:
        with zipfile.ZipFile(path) as zf:
            return {n.removesuffix(".npy") for n in zf.namelist()}
    except (zipfile.BadZipFile, OSError):
        return set()


def _fps(path: Path, data: dict[str, np.ndarray], fps: float | None) -> float:
    rate = source_rate(path, np.ravel(data["fps"])[0] if "fps" in data else None, fps)
    if rate is None or not np.isfinite(rate) or rate <= 0:
        raise conversion_error(path, "no valid frame rate stored: pass --fps", field="fps")
    return float(rate)


def _bodies(path: Path, data: dict[str, np.ndarray], names: list[str], drop: tuple[str, ...] = ("world",)
            ) -> tuple[tuple[str, ...] | None, np.ndarray | None, np.ndarray | None]:
    if "body_pos_w" not in data or "body_quat_w" not in data:
        return None, None, None
    keep = [i for i, n in enumerate(names) if n not in drop]
    pos = np.asarray(data["body_pos_w"], dtype=np.float64)[:, keep]
    quat = unit_quaternions(path, np.asarray(data["body_quat_w"], dtype=np.float64)[:, keep], "body_quat_w")
    return tuple(names[i] for i in keep), pos, quat


class NpzConverter(SignedFormatConverter):
    """An NPZ format: ``.npz``, or a zip whose first member is a ``.npy`` array; a subclass names the arrays
    its content holds (``member_keys``) and those that mark another format (``foreign_keys``)."""

    suffixes = (".npz",)
    signature = staticmethod(npz_signature)
    member_keys: frozenset[str]
    foreign_keys: frozenset[str] = frozenset()

    def sniff_content(self, path: Path) -> bool:
        keys = _keys(path)
        return self.member_keys <= keys and not self.foreign_keys & keys


class BeyondMimicNpzConverter(NpzConverter):
    """joint_pos/joint_vel (T,29) and body_* over 30 bodies in MuJoCo depth-first order, body 0 the root."""

    format_id = "beyondmimic-npz"
    priority = 50
    description = "BeyondMimic/mjlab NPZ (fps, joint_pos, body_pos_w, body_quat_w w,x,y,z; body 0 = pelvis)"
    member_keys = frozenset({"joint_pos", "body_pos_w", "body_quat_w"})
    foreign_keys = frozenset({"joint_names", "meta"})  # holosoma's names; an HDMI file's meta

    def read(self, path: Path, *, fps: float | None = None) -> list[ConvertedClip]:
        data = _load(path)
        require_keys(path, data, ("joint_pos", "body_pos_w", "body_quat_w"))
        q = np.asarray(data["joint_pos"], dtype=np.float64)
        body_pos, body_quat = data["body_pos_w"], data["body_quat_w"]
        check_frames(path, q.shape[0], body_pos_w=body_pos, body_quat_w=body_quat)
        check_finite(path, joint_pos=q, body_pos_w=body_pos, body_quat_w=body_quat)
        joint_names = joint_names_for_dof(path, q.shape[1])
        profile_bodies = list(get_profile("unitree_g1_29dof").body_names)
        if body_pos.shape[1] != len(profile_bodies):
            raise conversion_error(path, f"{body_pos.shape[1]} bodies; the G1 model has {len(profile_bodies)}",
                                   field="body_pos_w")
        names, bpos, bquat = _bodies(path, data, profile_bodies)
        assert bpos is not None and bquat is not None
        return [ConvertedClip(source_path=path, fps=_fps(path, data, fps), joint_names=joint_names, joint_pos=q,
                              root_pos=bpos[:, 0], root_quat_wxyz=bquat[:, 0], body_names=names, body_pos=bpos,
                              body_quat_wxyz=bquat, facts={"stored_joint_vel": "joint_vel" in data})]


class HolosomaNpzConverter(NpzConverter):
    """joint_pos is the MuJoCo qpos (root xyz, root quat w,x,y,z, joints); bodies looked up by name."""

    format_id = "holosoma-npz"
    priority = 40
    description = "holosoma NPZ (qpos/qvel layout, joint_names, body_names; 'world' body dropped)"
    member_keys = frozenset({"joint_pos", "joint_names", "body_names"})

    def read(self, path: Path, *, fps: float | None = None) -> list[ConvertedClip]:
        data = _load(path)
        require_keys(path, data, ("joint_pos", "joint_names"))
        qpos = np.asarray(data["joint_pos"], dtype=np.float64)
        names = [str(n) for n in data["joint_names"]]
        if qpos.ndim != 2 or qpos.shape[1] != 7 + len(names):
            raise conversion_error(path, f"joint_pos has shape {list(qpos.shape)}; expected (T, 7 + "
                                   f"{len(names)}) = root xyz, root quaternion, joints", field="joint_pos")
        check_frames(path, qpos.shape[0])
        check_finite(path, joint_pos=qpos)
        quat = unit_quaternions(path, qpos[:, 3:7], "joint_pos[:, 3:7]")
        body_names = [str(n) for n in data.get("body_names", [])]
        bnames, bpos, bquat = _bodies(path, data, body_names) if body_names else (None, None, None)
        facts: dict[str, object] = {"stored_joint_vel": "joint_vel" in data}
        if any(k.startswith("object_") for k in data):
            facts["object_arrays"] = sorted(k for k in data if k.startswith("object_"))
        return [ConvertedClip(source_path=path, fps=_fps(path, data, fps), joint_names=tuple(names),
                              joint_pos=qpos[:, 7:], root_pos=qpos[:, :3], root_quat_wxyz=quat, body_names=bnames,
                              body_pos=bpos, body_quat_wxyz=bquat, facts=facts)]


class HdmiNpzConverter(NpzConverter):
    """BeyondMimic's keys plus object_contact; fps, joint_names and body_names in a meta.json beside it."""

    format_id = "hdmi-npz"
    priority = 30  # BeyondMimic's arrays plus a meta.json: tried before BeyondMimic and holosoma
    description = "HDMI NPZ with meta.json (fps, joint_names, body_names), body 0 = pelvis"
    member_keys = frozenset({"joint_pos", "body_pos_w"})

    @staticmethod
    def meta_path(path: Path) -> Path | None:
        for candidate in (path.with_suffix(".json"), path.with_name("meta.json")):
            if candidate.is_file():
                return candidate
        return None

    def claims(self, path: Path, head: bytes) -> bool:
        """An NPZ with a meta.json beside it (other damaged NPZs are BeyondMimic's or holosoma's)."""
        return super().claims(path, head) and self.meta_path(path) is not None

    def sniff_content(self, path: Path) -> bool:
        return self.meta_path(path) is not None and super().sniff_content(path)

    def read(self, path: Path, *, fps: float | None = None) -> list[ConvertedClip]:
        meta_file = self.meta_path(path)
        if meta_file is None:
            raise conversion_error(path, "no meta.json beside the NPZ", field="meta.json")
        try:
            meta = json.loads(meta_file.read_text())
        except json.JSONDecodeError as exc:
            raise conversion_error(meta_file, f"not valid JSON: {exc}") from exc
        require_keys(meta_file, meta, ("joint_names", "body_names"))
        data = _load(path)
        require_keys(path, data, ("joint_pos", "body_pos_w", "body_quat_w"))
        q = np.asarray(data["joint_pos"], dtype=np.float64)
        check_frames(path, q.shape[0], body_pos_w=data["body_pos_w"], body_quat_w=data["body_quat_w"])
        check_finite(path, joint_pos=q, body_pos_w=data["body_pos_w"])
        body_names = [str(n) for n in meta["body_names"]]
        if len(body_names) != data["body_pos_w"].shape[1]:
            raise conversion_error(meta_file, f"{len(body_names)} body_names for {data['body_pos_w'].shape[1]} "
                                   "bodies in the NPZ", field="body_names")
        names, bpos, bquat = _bodies(path, data, body_names)
        assert bpos is not None and bquat is not None and names is not None
        root = names.index("pelvis") if "pelvis" in names else 0
        rate = source_rate(path, meta.get("fps") or (np.ravel(data["fps"])[0] if "fps" in data else None), fps)
        if not rate:
            raise conversion_error(path, "no frame rate in meta.json or the NPZ: pass --fps", field="fps")
        facts: dict[str, object] = {"stored_joint_vel": "joint_vel" in data, "meta": meta_file.name}
        if "object_contact" in data:
            facts["object_contact_frames"] = int(np.count_nonzero(np.any(data["object_contact"] > 0.5, axis=-1)))
        return [ConvertedClip(source_path=path, fps=float(rate), joint_names=tuple(map(str, meta["joint_names"])),
                              joint_pos=q, root_pos=bpos[:, root], root_quat_wxyz=bquat[:, root], body_names=names,
                              body_pos=bpos, body_quat_wxyz=bquat, facts=facts)]
