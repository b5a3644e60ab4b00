"""Layer 3: presence, dtype, shape, frame count, finiteness, unit quaternions, rate."""

from __future__ import annotations

from typing import Any

import numpy as np

from skillmotion_io.core.findings import Finding
from skillmotion_io.model.trajectory import CANONICAL_FPS, content_sha256
from skillmotion_io.spec_resources import allowed_dtypes, array_specs

QUAT_NORM_TOLERANCE = 1e-3
MIN_FPS, MAX_FPS = 1.0, 1000.0
FPS_CANONICAL_TOLERANCE = 1e-6  # Hz: "30 Hz" means 30 within this
RATE_TOLERANCE_HZ = 1e-6  # reference_rate_hz restates fps
DURATION_TOLERANCE_S = 1e-3  # duration_s restates (T - 1) / fps, rounded to the millisecond at most


def check_arrays(meta: dict[str, Any], arrays: dict[str, np.ndarray],
                 unreadable: set[str]) -> tuple[list[Finding], dict[str, np.ndarray]]:
    """Findings, and the arrays that passed shape/dtype checks (later layers use only those)."""
    out: list[Finding] = []
    traj = meta["trajectory"]
    T = int(traj["num_frames"])
    n = len(traj["joint_names"])
    body_names = traj.get("body_names")
    B = len(body_names) if body_names is not None else None
    declared = traj["dtype"]
    good: dict[str, np.ndarray] = {}

    has_body_arrays = any(name in arrays or name in unreadable for name in ("body_pos", "body_quat"))
    if body_names is not None and not all(n in arrays or n in unreadable for n in ("body_pos", "body_quat")):
        out.append(Finding.make("SKM308", "trajectory.body_names",
                                "body_names is present but body_pos and body_quat are not both stored"))
    elif body_names is None and has_body_arrays:
        out.append(Finding.make("SKM308", "trajectory.body_names",
                                "body arrays are stored but trajectory.body_names is missing"))

    for spec in array_specs():
        field = f"trajectory.{spec.name}"
        if spec.name in unreadable:
            continue
        arr = arrays.get(spec.name)
        if arr is None:
            if spec.required:
                out.append(Finding.make("SKM104", field, f"required array {spec.name} is missing"))
            continue
        if spec.shape[-2:-1] == ("B",) and B is None:
            continue  # already reported as SKM308
        dtype = str(arr.dtype)
        if dtype not in allowed_dtypes() or dtype != declared:
            out.append(Finding.make("SKM302", field,
                                    f"dtype {dtype}; expected trajectory.dtype {declared} (one of "
                                    f"{', '.join(allowed_dtypes())})", dtype))
            continue
        expected = spec.expected_shape(T, n, B)
        if arr.ndim != len(expected) or tuple(arr.shape[1:]) != expected[1:]:
            out.append(Finding.make("SKM301", field,
                                    f"shape {list(arr.shape)}; expected {list(spec.shape)} = {list(expected)}",
                                    list(arr.shape)))
            continue
        if arr.shape[0] != T:
            out.append(Finding.make("SKM305", field,
                                    f"{arr.shape[0]} frames; trajectory.num_frames says {T}", int(arr.shape[0])))
            continue
        good[spec.name] = arr

    for name, arr in list(good.items()):
        finite = np.isfinite(arr)
        if not finite.all():
            bad = np.argwhere(~finite)
            out.append(Finding.make("SKM303", f"trajectory.{name}",
                                    f"{int(bad.shape[0])} non-finite values, first at index {bad[0].tolist()}",
                                    {"count": int(bad.shape[0]), "first_index": bad[0].tolist()}))
            del good[name]

    for name in ("root_quat", "body_quat"):
        if name in good:
            norms = np.linalg.norm(good[name].astype(np.float64), axis=-1)
            dev = np.abs(norms - 1.0)
            if dev.max() > QUAT_NORM_TOLERANCE:
                idx = np.unravel_index(int(np.argmax(dev)), dev.shape)
                out.append(Finding.make("SKM304", f"trajectory.{name}",
                                        f"quaternion norm {norms[idx]:.6f} at index {list(map(int, idx))}; "
                                        f"must be 1 within {QUAT_NORM_TOLERANCE}",
                                        {"max_norm_deviation": float(dev.max()),
                                         "index": list(map(int, idx))}))

    fps = float(traj["fps"])
    out += _metadata_rates(meta, fps, frame_count_ok=not any(f.code == "SKM305" for f in out))
    if not MIN_FPS <= fps <= MAX_FPS:
        out.append(Finding.make("SKM306", "trajectory.fps",
                                f"{fps} Hz is outside [{MIN_FPS:g}, {MAX_FPS:g}] Hz", fps))
    elif abs(fps - CANONICAL_FPS) > FPS_CANONICAL_TOLERANCE:
        out.append(Finding.make("SKM307", "trajectory.fps",
                                f"{fps:g} Hz; the canonical rate is {CANONICAL_FPS:g} Hz", fps))
    return out, good


def _metadata_rates(meta: dict[str, Any], fps: float, *, frame_count_ok: bool) -> list[Finding]:
    """SKM309 and SKM310: the rate and duration the metadata restates agree with fps and T."""
    out: list[Finding] = []
    ref = meta["execution"]["interface"]["reference_rate_hz"]
    if abs(float(ref) - fps) > RATE_TOLERANCE_HZ:
        out.append(Finding.make("SKM309", "execution.interface.reference_rate_hz",
                                f"reference_rate_hz {ref:g} differs from trajectory.fps {fps:g}", ref))
    T = int(meta["trajectory"]["num_frames"])
    duration = meta["semantic"]["attributes"]["duration_s"]
    expected = (T - 1) / fps
    if frame_count_ok and abs(float(duration) - expected) > DURATION_TOLERANCE_S:
        out.append(Finding.make("SKM310", "semantic.attributes.duration_s",
                                f"duration_s {duration:g} s; (num_frames - 1) / fps is {expected:g} s",
                                {"stored": duration, "expected": expected}))
    return out


def check_checksum(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> list[Finding]:
    stored = meta["trajectory"].get("content_sha256")
    if stored is None:
        return []
    actual = content_sha256(arrays)
    if actual != stored:
        return [Finding.make("SKM107", "trajectory.content_sha256",
                             "arrays do not hash to the stored content_sha256 (data changed or corrupted)",
                             {"stored": stored, "actual": actual})]
    return []
