"""A tracker assembled from a declarative spec: a user's own ONNX or TorchScript policy
without writing Python.

The spec (JSON) names the policy file, the physics and PD conventions, the action
mapping and the observation as blocks of terms. Each term is one quantity the
robot or the reference provides, with a scale, optional zeroed slots and, for
reference terms, a lead time. A block may carry history: ``history`` previous
values of the block, either after the current one, oldest first (TWIST2's layout)
or as one window oldest first ending with the current one.

Example (TWIST2's observation, which ``specs/twist2.json`` beside this module spells out;
``asset:NAME`` is a pinned asset, anything else a path relative to the spec)::

    {"name": "my-twist2", "policy": "asset:twist2", "control_dt": 0.02, "decimation": 20,
     "kp": [...], "kd": [...], "effort_limit": [...], "default_pose": [...],
     "action": {"scale": 0.5, "clip": 10},
     "observation": [
        {"history": 10, "history_layout": "current_then_oldest_first", "terms": [
            {"term": "ref_root_lin_vel_local_xy", "lead_s": 0.02}, ...]},
        {"terms": [{"term": "ref_root_lin_vel_local_xy"}, ...]}]}
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skillmotion_io import rotations
from skillmotion_io.core.errors import UsageError
from skillmotion_runner.g1_constants import NUM_JOINTS
from skillmotion_runner.reference import Reference, RefState
from skillmotion_runner.trackers.base import PolicyInput, PolicyTracker, Proprio, TrackerSpec
from skillmotion_runner.trackers.twist2 import roll_pitch


@dataclass
class TermContext:
    t: float
    proprio: Proprio
    reference: Reference
    default: np.ndarray
    last_action: np.ndarray

    def ref(self, lead_s: float) -> RefState:
        return self.reference.at(self.t + lead_s)


def _ref_lin_vel_local_xy(c: TermContext, lead: float) -> np.ndarray:
    r = c.ref(lead)
    return rotations.quat_rotate_inverse(r.root_quat, r.root_lin_vel)[:2]


def _ref_yaw_rate_local(c: TermContext, lead: float) -> np.ndarray:
    r = c.ref(lead)
    return rotations.quat_rotate_inverse(r.root_quat, r.root_ang_vel)[2:3]


TERMS: dict[str, Callable[[TermContext, float], np.ndarray]] = {
    # the reference, at t + lead_s
    "ref_root_lin_vel_local_xy": _ref_lin_vel_local_xy,
    "ref_root_height": lambda c, lead: c.ref(lead).root_pos[2:3],
    "ref_roll_pitch": lambda c, lead: np.array(roll_pitch(c.ref(lead).root_quat)),
    "ref_yaw_rate_local": _ref_yaw_rate_local,
    "ref_joint_pos": lambda c, lead: c.ref(lead).joint_pos,
    "ref_joint_vel": lambda c, lead: c.ref(lead).joint_vel,
    # the robot
    "base_ang_vel_body": lambda c, lead: c.proprio.root_ang_vel_body,
    "roll_pitch": lambda c, lead: np.array(roll_pitch(c.proprio.root_quat)),
    "projected_gravity": lambda c, lead: rotations.quat_rotate_inverse(c.proprio.root_quat,
                                                                        np.array([0.0, 0.0, -1.0])),
    "joint_pos": lambda c, lead: c.proprio.q,
    "joint_pos_rel": lambda c, lead: c.proprio.q - c.default,
    "joint_vel": lambda c, lead: c.proprio.qd,
    "last_action": lambda c, lead: c.last_action,
}
HISTORY_LAYOUTS = ("current_then_oldest_first", "window_oldest_first")


@dataclass(frozen=True)
class TermSpec:
    term: str
    scale: float = 1.0
    lead_s: float = 0.0
    zero: tuple[int, ...] = ()

    def value(self, ctx: TermContext) -> np.ndarray:
        v = np.array(TERMS[self.term](ctx, self.lead_s), dtype=np.float64) * self.scale
        if self.zero:
            v[list(self.zero)] = 0.0
        return v


@dataclass(frozen=True)
class BlockSpec:
    terms: tuple[TermSpec, ...]
    history: int = 0
    history_layout: str = "current_then_oldest_first"


def _parse(doc: dict[str, Any], where: str) -> tuple[TrackerSpec, tuple[BlockSpec, ...], dict[str, Any]]:
    def need(key: str) -> Any:
        if key not in doc:
            raise UsageError(f"tracker spec lacks {key!r}", path=where, field=key)
        return doc[key]

    blocks = []
    for i, b in enumerate(need("observation")):
        layout = b.get("history_layout", "current_then_oldest_first")
        if layout not in HISTORY_LAYOUTS:
            raise UsageError(f"unknown history_layout {layout!r}; known: {', '.join(HISTORY_LAYOUTS)}", path=where,
                             field=f"observation/{i}/history_layout")
        terms = []
        for j, t in enumerate(b["terms"]):
            if t.get("term") not in TERMS:
                raise UsageError(f"unknown observation term {t.get('term')!r}; known: {', '.join(TERMS)}",
                                 path=where, field=f"observation/{i}/terms/{j}")
            terms.append(TermSpec(term=t["term"], scale=float(t.get("scale", 1.0)), lead_s=float(t.get("lead_s", 0.0)),
                                  zero=tuple(int(k) for k in t.get("zero", ()))))
        blocks.append(BlockSpec(terms=tuple(terms), history=int(b.get("history", 0)), history_layout=layout))
    per_joint_keys = ("kp", "kd", "effort_limit", "default_pose")
    values = {k: tuple(float(x) for x in need(k)) for k in per_joint_keys}
    for k, v in values.items():
        if len(v) != NUM_JOINTS:
            raise UsageError(f"{k} has {len(v)} values, the G1 has {NUM_JOINTS} joints", path=where, field=k)
    armature = doc.get("armature")
    spec = TrackerSpec(name=str(need("name")), description=str(doc.get("description", f"declarative tracker {where}")),
                       control_dt=float(need("control_dt")), decimation=int(need("decimation")),
                       armature=None if armature is None else tuple(float(a) for a in armature),
                       version=str(doc.get("version", "")), extra={"spec_file": where}, kp=values["kp"],
                       kd=values["kd"], effort_limit=values["effort_limit"], default_pose=values["default_pose"])
    return spec, tuple(blocks), dict(doc.get("action", {}))


class DeclarativeTracker(PolicyTracker):
    def __init__(self, spec_path: Path, policy_path: Path | None = None) -> None:
        spec_path = Path(spec_path)
        try:
            doc = json.loads(spec_path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise UsageError(f"cannot read tracker spec: {exc}", path=str(spec_path)) from None
        self.spec, self.blocks, action = _parse(doc, str(spec_path))
        self.action_scale = float(action.get("scale", 1.0))
        self.action_clip = action.get("clip")
        if policy_path is None and "policy" not in doc:
            raise UsageError("tracker spec names no policy file", path=str(spec_path), field="policy")
        self.policy = load_policy(Path(policy_path) if policy_path else resolve_policy(doc["policy"], spec_path),
                                  doc.get("format"))
        self.default = np.array(self.spec.default_pose)

    def _block(self, block: BlockSpec, ctx: TermContext) -> np.ndarray:
        return np.concatenate([term.value(ctx) for term in block.terms])

    def reset(self, reference: Reference, proprio: Proprio) -> None:
        self.reference = reference
        self.last_action = np.zeros(NUM_JOINTS)
        ctx = TermContext(0.0, proprio, reference, self.default, self.last_action)
        self.histories = [deque([self._block(b, ctx)] * b.history, maxlen=b.history) for b in self.blocks]

    def observation(self, t: float, proprio: Proprio) -> tuple[np.ndarray, list[np.ndarray]]:
        """The policy's input at time ``t`` and each block's current value (pushed to the histories by act)."""
        ctx = TermContext(t, proprio, self.reference, self.default, self.last_action)
        parts, currents = [], []
        for block, history in zip(self.blocks, self.histories):
            current = self._block(block, ctx)
            currents.append(current)
            if block.history == 0:
                parts.append(current)
            elif block.history_layout == "current_then_oldest_first":
                parts.extend([current, *history])
            else:
                parts.extend([*list(history)[1:], current])
        return np.concatenate(parts), currents

    def observe(self, t: float, proprio: Proprio) -> PolicyInput:
        obs, self._currents = self.observation(t, proprio)
        return obs, {}

    def finish(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        for block, history, current in zip(self.blocks, self.histories, self._currents):
            if block.history:
                history.append(current)
        self.last_action = action
        clipped = action if self.action_clip is None else np.clip(action, -self.action_clip, self.action_clip)
        return self.default + self.action_scale * clipped, action


class TorchScriptPolicy:
    """A TorchScript policy (e.g. GMT's); needs the optional extra ``skillmotion[torch]``."""

    def __init__(self, path: Path) -> None:
        try:
            import torch
        except ImportError:
            raise UsageError("TorchScript policies need torch: pip install 'skillmotion[torch]'",
                             path=str(path)) from None
        torch.set_num_threads(1)
        self.batched = False  # batch results are not guaranteed row-identical: one episode per call
        self.torch = torch
        self.module = torch.jit.load(str(path), map_location="cpu").eval()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with self.torch.no_grad():
            out = self.module(self.torch.as_tensor(obs, dtype=self.torch.float32)[None])
        return out[0].numpy().astype(np.float64)


def resolve_policy(ref: str, spec_path: Path) -> Path:
    """``asset:NAME[/PATH]`` is a file of a pinned asset (fetched on demand); anything else a path
    relative to the spec file."""
    if ref.startswith("asset:"):
        from skillmotion_io.assets import asset_path

        name, _, inner = ref.removeprefix("asset:").partition("/")
        return asset_path(name, inner)
    return spec_path.parent / ref


def load_policy(path: Path, fmt: str | None) -> Callable[[np.ndarray], np.ndarray]:
    from skillmotion_runner.trackers.onnx_policy import OnnxPolicy

    fmt = fmt or ("torchscript" if path.suffix in (".pt", ".jit", ".ts") else "onnx")
    if fmt == "onnx":
        return OnnxPolicy(path)
    if fmt == "torchscript":
        return TorchScriptPolicy(path)
    raise UsageError(f"unknown policy format {fmt!r} (onnx or torchscript)", path=str(path), field="format")
