"""The NumPy backend: forward kinematics read from an MJCF file, for installs without MuJoCo.

Converting, validating and exporting need where bodies and collision geometry are, not
dynamics, so the core install computes them from the model's kinematic tree: body
frames, hinge and slide joints, a free root, and the colliding primitives (spheres,
capsules, boxes, cylinders, ellipsoids; mesh geoms are visual and dropped, as
:func:`skillmotion_io.kinematics.mujoco.strip_visuals` drops them for MuJoCo). It follows
``mj_kinematics`` step by step, so it agrees with MuJoCo to rounding
(tests/test_core_install.py compares the two on real clips). Frames are computed for all
time steps at once.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skillmotion_io.kinematics.base import BodyStates, RobotKinematics
from skillmotion_io.rotations import quat_mul, quat_normalize

_GEOM_DEFAULTS = {"type": "sphere", "contype": "1", "conaffinity": "1", "pos": "0 0 0", "quat": "1 0 0 0",
                  "size": "0 0 0"}
_JOINT_DEFAULTS = {"type": "hinge", "pos": "0 0 0", "axis": "0 0 1", "ref": "0"}
_UNSUPPORTED_FRAME = ("euler", "axisangle", "xyaxes", "zaxis")


class MjcfError(ValueError):
    """The MJCF file uses a feature this reader does not implement."""


def _vec(text: str) -> np.ndarray:
    return np.array([float(x) for x in text.split()], dtype=np.float64)


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) -> (..., 3, 3) rotation matrices."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def _quat_z_to_vec(v: np.ndarray) -> np.ndarray:
    """The rotation taking +z onto the unit vector ``v`` (MuJoCo's ``mju_quatZ2Vec``)."""
    cross = np.cross([0.0, 0.0, 1.0], v)
    s = np.linalg.norm(cross)
    if s < 1e-10:
        return np.array([1.0, 0, 0, 0]) if v[2] >= 0 else np.array([0.0, 1, 0, 0])
    angle = np.arctan2(s, v[2])
    axis = cross / s
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


@dataclass
class _Joint:
    name: str
    type: str  # free, hinge or slide
    pos: np.ndarray
    axis: np.ndarray
    ref: float
    qposadr: int
    dofadr: int


@dataclass
class _Body:
    name: str
    parent: int
    pos: np.ndarray
    quat: np.ndarray
    joints: list[_Joint] = field(default_factory=list)


@dataclass(frozen=True)
class MjcfGeometry:
    """The colliding geoms (ids count the non-mesh geoms in MuJoCo's order) and how low each reaches."""

    geom_ids: np.ndarray
    geom_names: tuple[str, ...]
    body: np.ndarray  # (G,) body index of each geom
    pos: np.ndarray  # (G, 3) in its body's frame
    zaxis: np.ndarray  # (G, 3) the geom's local z axis in its body's frame
    radius: np.ndarray
    half_length: np.ndarray
    foot_side: np.ndarray
    foot_body_ids: np.ndarray


class _Defaults:
    """MJCF default classes: each element's attributes over its class chain over MuJoCo's own."""

    def __init__(self, root: ET.Element) -> None:
        self.chain: dict[str, list[ET.Element]] = {}
        for top in root.findall("default"):
            self._walk(top, [])

    def _walk(self, node: ET.Element, parents: list[ET.Element]) -> None:
        chain = [*parents, node]
        self.chain[node.get("class", "main")] = chain
        for child in node.findall("default"):
            self._walk(child, chain)

    def resolve(self, element: ET.Element, cls: str, builtin: dict[str, str]) -> dict[str, str]:
        out = dict(builtin)
        for d in self.chain.get(cls, self.chain.get("main", [])):
            sub = d.find(element.tag)
            if sub is not None:
                out.update(sub.attrib)
        out.update(element.attrib)
        return out


class MjcfKinematics(RobotKinematics):
    """The kinematic tree of one MJCF model, evaluated with NumPy."""

    geometry: MjcfGeometry

    def __init__(self, profile: str = "unitree_g1_29dof", model_path: Path | None = None) -> None:
        super().__init__(profile)
        path = model_path or self._model_path(profile)
        root = ET.parse(path).getroot()
        compiler = root.find("compiler")
        if compiler is not None and compiler.get("angle", "degree") != "radian" and any(
                e.get(a) for e in root.iter() for a in ("euler", "axisangle")):
            raise MjcfError(f"{path}: angles in degrees are not supported")
        self._defaults = _Defaults(root)
        self._bodies: list[_Body] = []
        self._geoms: list[tuple[int, str, dict[str, str]]] = []  # (body, name, attributes) of non-mesh geoms
        worldbody = root.find("worldbody")
        if worldbody is None:
            raise MjcfError(f"{path}: no <worldbody>")
        self._nq = self._nv = 0
        for child in worldbody.findall("body"):
            self._add_body(child, -1, child.get("childclass", "main"))
        self._set_joint_maps()
        self.geometry = self._geometry()

    def _add_body(self, el: ET.Element, parent: int, cls: str) -> None:
        if any(el.get(a) for a in _UNSUPPORTED_FRAME):
            raise MjcfError(f"body {el.get('name')!r}: only pos and quat frames are supported")
        body = _Body(el.get("name", f"body{len(self._bodies) + 1}"), parent, _vec(el.get("pos", "0 0 0")),
                     quat_normalize(_vec(el.get("quat", "1 0 0 0"))))
        index = len(self._bodies)
        self._bodies.append(body)
        for child in el:
            if child.tag in ("joint", "freejoint"):
                attrs = {"type": "free"} if child.tag == "freejoint" else self._defaults.resolve(
                    child, child.get("class", cls), _JOINT_DEFAULTS)
                if child.tag == "freejoint":
                    attrs.update(child.attrib)
                self._add_joint(body, attrs)
            elif child.tag == "geom":
                attrs = self._defaults.resolve(child, child.get("class", cls), _GEOM_DEFAULTS)
                if attrs["type"] != "mesh":
                    self._geoms.append((index, attrs.get("name", ""), attrs))
        for child in el.findall("body"):
            self._add_body(child, index, child.get("childclass", cls))

    def _add_joint(self, body: _Body, attrs: dict[str, str]) -> None:
        kind = attrs.get("type", "hinge")
        if kind not in ("free", "hinge", "slide"):
            raise MjcfError(f"joint {attrs.get('name')!r}: type {kind!r} is not supported")
        axis = _vec(attrs.get("axis", "0 0 1"))
        joint = _Joint(attrs.get("name", ""), kind, _vec(attrs.get("pos", "0 0 0")), axis / np.linalg.norm(axis),
                       float(attrs.get("ref", "0")), self._nq, self._nv)
        self._nq += 7 if kind == "free" else 1
        self._nv += 6 if kind == "free" else 1
        body.joints.append(joint)

    def _set_joint_maps(self) -> None:
        joints = [j for b in self._bodies for j in b.joints]
        self.nq, self.nv = self._nq, self._nv
        self.joint_qpos = {j.name: j.qposadr for j in joints if j.type != "free"}
        self.joint_dof = {j.name: j.dofadr for j in joints if j.type != "free"}
        free = [j for j in joints if j.type == "free"]
        self.root_qpos = free[0].qposadr if free else None
        self.root_dof = free[0].dofadr if free else None
        self._body_names = tuple(b.name for b in self._bodies)

    def _geometry(self) -> MjcfGeometry:
        ids, names, body, pos, zaxis, radius, half = [], [], [], [], [], [], []
        # MuJoCo numbers geoms body by body in depth-first order, each body's in document order
        order = sorted(range(len(self._geoms)), key=lambda i: self._geoms[i][0])
        for g, i in enumerate(order):
            b, name, a = self._geoms[i]
            if int(a["contype"]) == 0 and int(a["conaffinity"]) == 0:
                continue
            size = _vec(a["size"])
            size = np.concatenate([size, np.zeros(max(0, 3 - size.size))])
            kind = a["type"]
            if "fromto" in a:
                ft = _vec(a["fromto"])
                d = ft[3:] - ft[:3]
                length = float(np.linalg.norm(d))
                p, z, h = (ft[:3] + ft[3:]) / 2, _quat_z_to_vec(d / length), length / 2
            else:
                p, z = _vec(a["pos"]), quat_normalize(_vec(a["quat"]))
                h = float(size[1]) if kind == "capsule" else 0.0
            if kind in ("sphere", "capsule"):
                r = float(size[0])
            elif kind in ("box", "cylinder", "ellipsoid"):  # bounded by its bounding sphere (MuJoCo's rbound)
                r = {"box": float(np.linalg.norm(size[:3])), "cylinder": float(np.hypot(size[0], h or size[1])),
                     "ellipsoid": float(np.max(size[:3]))}[kind]
                h = 0.0
            else:
                raise MjcfError(f"geom {name or g!r}: type {kind!r} is not supported")
            ids.append(g)
            names.append(name or f"geom{g}")
            body.append(b)
            pos.append(p)
            zaxis.append(_quat_to_mat(z)[:, 2])
            radius.append(r)
            half.append(h)
        foot_ids = [self._body_names.index(n) for n in self.profile.contact_bodies]
        foot_side = np.full(len(ids), -1)
        for side, b in enumerate(foot_ids):
            foot_side[np.array(body) == b] = side
        return MjcfGeometry(np.array(ids), tuple(names), np.array(body), np.array(pos), np.array(zaxis),
                            np.array(radius), np.array(half), foot_side, np.array(foot_ids, dtype=np.int64))

    @staticmethod
    def _model_path(profile: str) -> Path:
        from skillmotion_io.assets import robot_model_path

        return robot_model_path(profile)

    @property
    def body_names(self) -> tuple[str, ...]:
        return self._body_names

    def _frames(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[list[tuple[_Joint, np.ndarray]]]]:
        """(T, B, 3) body positions, (T, B, 4) orientations and each body's (joint, world anchor) list."""
        n = qpos.shape[0]
        xpos = np.empty((n, len(self._bodies), 3))
        xquat = np.empty((n, len(self._bodies), 4))
        anchors: list[list[tuple[_Joint, np.ndarray]]] = []
        for i, b in enumerate(self._bodies):
            if b.parent < 0:
                pos, quat = np.broadcast_to(b.pos, (n, 3)).copy(), np.broadcast_to(b.quat, (n, 4)).copy()
            else:
                pos = xpos[:, b.parent] + np.einsum("tij,j->ti", _quat_to_mat(xquat[:, b.parent]), b.pos)
                quat = quat_mul(xquat[:, b.parent], np.broadcast_to(b.quat, (n, 4)))
            here: list[tuple[_Joint, np.ndarray]] = []
            for j in b.joints:
                if j.type == "free":
                    pos = qpos[:, j.qposadr:j.qposadr + 3].astype(np.float64)
                    quat = quat_normalize(qpos[:, j.qposadr + 3:j.qposadr + 7].astype(np.float64))
                    here.append((j, pos.copy()))
                    continue
                rot = _quat_to_mat(quat)
                anchor = pos + np.einsum("tij,j->ti", rot, j.pos)
                here.append((j, anchor))
                if j.type == "slide":
                    pos = pos + np.einsum("tij,j->ti", rot, j.axis) * (qpos[:, j.qposadr] - j.ref)[:, None]
                    continue
                half = (qpos[:, j.qposadr] - j.ref) / 2
                local = np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * j.axis], axis=1)
                quat = quat_mul(quat, local)
                pos = anchor - np.einsum("tij,j->ti", _quat_to_mat(quat), j.pos)
            xpos[:, i], xquat[:, i] = pos, quat_normalize(quat)
            anchors.append(here)
        return xpos, xquat, anchors

    def sweep(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = self.geometry
        xpos, xquat, _ = self._frames(np.atleast_2d(qpos))
        rot = _quat_to_mat(xquat[:, g.body])  # (T, G, 3, 3)
        centre_z = xpos[:, g.body, 2] + np.einsum("tgj,gj->tg", rot[:, :, 2, :], g.pos)
        axis_z = np.einsum("tgj,gj->tg", rot[:, :, 2, :], g.zaxis)
        low = centre_z - np.abs(axis_z) * g.half_length - g.radius
        return low, xpos[:, g.foot_body_ids]

    def body_states(self, qpos: np.ndarray, qvel: np.ndarray | None = None) -> BodyStates:
        xpos, xquat, anchors = self._frames(np.atleast_2d(qpos))
        if qvel is None:
            return BodyStates(self.body_names, xpos, xquat)
        n, nb = xpos.shape[:2]
        lin, ang = np.zeros((n, nb, 3)), np.zeros((n, nb, 3))
        for i, b in enumerate(self._bodies):
            if b.parent >= 0:  # the parent's motion carried to this body's origin
                w = ang[:, b.parent]
                ang[:, i] = w
                lin[:, i] = lin[:, b.parent] + np.cross(w, xpos[:, i] - xpos[:, b.parent])
            for j, anchor in anchors[i]:
                if j.type == "free":
                    lin[:, i] = qvel[:, j.dofadr:j.dofadr + 3]
                    ang[:, i] = np.einsum("tij,tj->ti", _quat_to_mat(xquat[:, i]), qvel[:, j.dofadr + 3:j.dofadr + 6])
                    continue
                # the joint's axis in the world, from the body frame before this joint turned it
                axis = np.einsum("tij,j->ti", _quat_to_mat(xquat[:, i]), j.axis)
                rate = qvel[:, j.dofadr][:, None]
                if j.type == "slide":
                    lin[:, i] += axis * rate
                else:
                    ang[:, i] += axis * rate
                    lin[:, i] += np.cross(axis * rate, xpos[:, i] - anchor)
        return BodyStates(self.body_names, xpos, xquat, lin, ang)
