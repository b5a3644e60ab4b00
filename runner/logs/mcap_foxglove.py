"""The Foxglove-defined topics of the MCAP run log: their published schemas and their payloads.

``/tf`` (``foxglove.FrameTransforms``) and ``/joint_states`` (``foxglove.JointStates``) are
Foxglove's own message types, so their schemas are copied from foxglove-sdk's
``schemas/jsonschema`` rather than designed here; ``skillmotion_runner.logs.mcap_log`` writes them beside its
own topics. Kept apart from that module only for length: they are one format.
"""

from __future__ import annotations

from typing import Any

import orjson

WORLD_FRAME = "world"

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}


def _xyz(title: str, keys: str) -> dict[str, Any]:
    return {
        "title": title,
        "type": "object",
        "properties": {k: {"type": "number"} for k in keys},
        "required": list(keys),
    }


# foxglove-sdk schemas/jsonschema/FrameTransforms.json, structure and names as published
# (descriptions shortened). Foxglove recognises the message by the schema name; the text is for
# tools that validate.
FRAME_TRANSFORMS_SCHEMA: dict[str, Any] = {
    "title": "foxglove.FrameTransforms",
    "description": "An array of FrameTransform messages",
    "type": "object",
    "properties": {
        "transforms": {
            "type": "array",
            "items": {
                "title": "foxglove.FrameTransform",
                "description": "A transform between two reference frames in 3D space",
                "type": "object",
                "properties": {
                    "timestamp": {**_TIME, "description": "Timestamp of transform"},
                    "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
                    "child_frame_id": {"type": "string", "description": "Name of the child frame"},
                    "translation": _xyz("foxglove.Vector3", "xyz"),
                    "rotation": _xyz("foxglove.Quaternion", "xyzw"),
                },
                "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
            },
            "description": "Array of transforms",
        }
    },
    "required": ["transforms"],
}

# foxglove-sdk schemas/jsonschema/JointStates.json (descriptions shortened).
JOINT_STATES_SCHEMA: dict[str, Any] = {
    "title": "foxglove.JointStates",
    "description": "The state of a set of joints at a given time.",
    "type": "object",
    "properties": {
        "timestamp": {**_TIME, "description": "Timestamp of the joint states"},
        "joints": {
            "type": "array",
            "items": {
                "title": "foxglove.JointState",
                "description": "The state of a single joint (revolute or prismatic).",
                "type": "object",
                "properties": {
                    "name": {"type": "string", "description": "Joint name"},
                    "position": {"type": "number", "description": "rad or m"},
                    "velocity": {"type": "number", "description": "rad/s or m/s"},
                    "acceleration": {"type": "number", "description": "rad/s^2 or m/s^2"},
                    "effort": {"type": "number", "description": "Nm or N"},
                },
                "required": ["name"],
            },
            "description": "Joint states",
        },
    },
    "required": ["timestamp", "joints"],
}


def _transform(stamp: Any, child: str, pos: list[Any], quat_wxyz: list[Any]) -> dict[str, Any]:
    w, x, y, z = quat_wxyz
    return {
        "timestamp": stamp,
        "parent_frame_id": WORLD_FRAME,
        "child_frame_id": child,
        "translation": {"x": pos[0], "y": pos[1], "z": pos[2]},
        "rotation": {"x": x, "y": y, "z": z, "w": w},
    }


class FoxgloveMessages:
    """``/tf`` and ``/joint_states`` payloads: the dicts built once per episode, numbers replaced per message.

    Measured faster than building the dicts per message and than rendering the JSON from
    templates with the numbers as tokens: orjson walks the structure, and only the numbers (Python
    floats from ``tolist``, as before) are new per message.
    """

    def __init__(self, frames: list[str], joint_names: list[str]) -> None:
        self._stamp = {"sec": 0, "nsec": 0}
        self._tf = {"transforms": [_transform(self._stamp, c, [0.0] * 3, [1.0, 0.0, 0.0, 0.0]) for c in frames]}
        self._translations = [t["translation"] for t in self._tf["transforms"]]
        self._rotations = [t["rotation"] for t in self._tf["transforms"]]
        self._joint_names = joint_names
        self._joint_states: dict[int, tuple[dict[str, Any], list[dict[str, Any]]]] = {}

    def tf(self, ns: int, pos: list[list[float]], quat_wxyz: list[list[float]]) -> bytes:
        self._stamp["sec"], self._stamp["nsec"] = divmod(ns, 1_000_000_000)
        for t, r, p, q in zip(self._translations, self._rotations, pos, quat_wxyz):
            t["x"], t["y"], t["z"] = p
            r["w"], r["x"], r["y"], r["z"] = q
        return orjson.dumps(self._tf)

    def joint_states(self, ns: int, q: list[float], qd: list[float], effort: list[float]) -> bytes:
        n = min(len(self._joint_names), len(q), len(qd), len(effort))  # zip's length, as the names' zip
        if n not in self._joint_states:
            joints = [{"name": name, "position": 0.0, "velocity": 0.0, "effort": 0.0}
                      for name in self._joint_names[:n]]
            self._joint_states[n] = ({"timestamp": self._stamp, "joints": joints}, joints)
        message, joints = self._joint_states[n]
        self._stamp["sec"], self._stamp["nsec"] = divmod(ns, 1_000_000_000)
        for j, p, v, e in zip(joints, q, qd, effort):
            j["position"], j["velocity"], j["effort"] = p, v, e
        return orjson.dumps(message)
