"""The robot's visual meshes, read from its MuJoCo model at the detail a recording asks for.

Every recording carries the meshes, so their size is the fixed cost of each episode's log. The
detail (``MESH_DETAILS``) is the user's trade between that cost and the picture: ``full`` is the
model's own meshes, ``simplified`` (the default, what every recording carried before the choice
existed) merges vertices by clustering on a ``MESH_CELL_M`` grid, and ``none`` logs no mesh at
all: each body is drawn as an ellipsoid fitted to its meshes' box (``BodyShape``). Meshes get
smooth normals because Rerun draws meshes unlit without. How they are logged (once per
recording, the reference ghost an instance of them) is ``rerun_figure``'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from skillmotion_io.rotations import quat_rotate
from skillmotion_runner.logs.mesh_detail import DEFAULT_MESHES, MESH_DETAILS
from skillmotion_runner.logs.rerun_style import rgba8

DEFAULT_PROFILE = "unitree_g1_29dof"  # the embodiment whose model is used when none is given
VISUAL_GROUP = 2  # mjlab's g1.xml puts its visual meshes in geom group 2 (collision: group 3)
MESH_CELL_M = 0.004  # vertex-clustering grid: the G1's STL meshes shrink 4x (197k -> 46k vertices)
# The grid each detail clusters on (0: the model's meshes as they are). ``none`` keeps no mesh, but
# its body shapes are fitted to the simplified ones (the box of a body barely moves).
_DETAIL_CELL_M = {"full": 0.0, "simplified": MESH_CELL_M, "none": MESH_CELL_M}

# int(), not the enums: ``numpy_int in (enum, ...)`` is False even where ``numpy_int == enum`` holds.
_SCALAR_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


@dataclass(frozen=True, eq=False)
class MeshGeom:
    """One visual mesh geom, in the frame of its body, ready to be logged as ``rr.Mesh3D``."""

    geom: int
    body: str
    vertices: np.ndarray  # (V, 3) float32, mesh frame (= geom frame in MuJoCo)
    triangles: np.ndarray  # (F, 3) uint32
    normals: np.ndarray  # (V, 3) float32, smooth (area-weighted); Rerun draws meshes unlit without
    pos: np.ndarray  # (3,) geom position in its body
    quat_xyzw: np.ndarray  # (4,) geom orientation in its body
    rgba: np.ndarray  # (4,) uint8, from the material if the geom has one, else the geom rgba


@dataclass(frozen=True, eq=False)
class BodyShape:
    """A body drawn without its meshes (and the ghost's tint): the ellipsoid inscribed in their box."""

    body: str
    center: np.ndarray  # (3,) in the body frame
    half_size: np.ndarray  # (3,) along the body's axes
    rgba: np.ndarray  # (4,) uint8, the colour of the body's largest mesh


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A loaded MJCF with what logging needs of it, at one mesh detail."""

    model: mujoco.MjModel
    meshes: tuple[MeshGeom, ...]  # empty for detail "none"
    body_names: tuple[str, ...]  # bodies 1..nbody-1 (without "world")
    joint_qpos: dict[str, int]  # hinge/slide joint name -> qpos address
    root_qpos: int | None  # qpos address of the free joint, None for a fixed base
    detail: str = DEFAULT_MESHES
    shapes: tuple[BodyShape, ...] = ()  # one per body that has visual meshes


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Smooth per-vertex normals, each the area-weighted mean of its faces' normals."""
    v = vertices.astype(np.float64)
    a, b, c = (v[triangles[:, k]] for k in range(3))
    face = np.cross(b - a, c - a)  # length = 2 x area: larger faces weigh more
    n = np.zeros_like(v)
    for k in range(3):
        for axis in range(3):
            n[:, axis] += np.bincount(triangles[:, k], weights=face[:, axis], minlength=len(v))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.where(length > 0, length, 1.0)).astype(np.float32)


def simplify_mesh(vertices: np.ndarray, triangles: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering: vertices within one ``cell``-sized grid box merge (to their mean) and
    triangles that collapse are dropped. Winding is kept. Every recording carries the meshes, so
    their size is the fixed cost of each episode's log; 4 mm is invisible at robot scale."""
    if cell <= 0 or len(vertices) == 0:
        return vertices, triangles
    keys = np.floor(vertices.astype(np.float64) / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    merged = np.zeros((counts.size, 3))
    np.add.at(merged, inverse, vertices.astype(np.float64))
    merged /= counts[:, None]
    tri = inverse[triangles]
    keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    return merged.astype(np.float32), tri[keep].astype(np.uint32)


def visual_mesh_geoms(model: mujoco.MjModel, group: int = VISUAL_GROUP, cell: float = MESH_CELL_M) -> list[MeshGeom]:
    """The model's visual mesh geoms (mesh type, ``group``); all mesh geoms if none is in it.

    The fallback keeps models that do not follow mjlab's group convention drawable. Meshes are
    simplified by vertex clustering on a ``cell`` grid (0: as they are).
    """
    is_mesh = model.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    ids = np.flatnonzero(is_mesh & (model.geom_group == group))
    if ids.size == 0:
        ids = np.flatnonzero(is_mesh)
    out = []
    for g in ids.tolist():
        mesh = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
        vertices, triangles = simplify_mesh(np.array(model.mesh_vert[v0:v0 + nv], dtype=np.float32),
                                            np.array(model.mesh_face[f0:f0 + nf], dtype=np.uint32), cell)
        mat = int(model.geom_matid[g])
        rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
        w, x, y, z = model.geom_quat[g]
        out.append(MeshGeom(
            geom=g,
            body=model.body(int(model.geom_bodyid[g])).name,
            vertices=vertices,
            triangles=triangles,
            normals=vertex_normals(vertices, triangles),
            pos=np.array(model.geom_pos[g], dtype=np.float64),
            quat_xyzw=np.array([x, y, z, w], dtype=np.float64),
            rgba=rgba8(rgba),
        ))
    return out


def body_shapes(meshes: tuple[MeshGeom, ...] | list[MeshGeom]) -> tuple[BodyShape, ...]:
    """Per body, the ellipsoid inscribed in the box (in the body frame) around all its meshes."""
    by_body: dict[str, list[MeshGeom]] = {}
    for m in meshes:
        by_body.setdefault(m.body, []).append(m)
    out = []
    for body, geoms in by_body.items():
        points = np.concatenate([
            quat_rotate(np.broadcast_to(m.quat_xyzw[[3, 0, 1, 2]], (len(m.vertices), 4)),
                        m.vertices.astype(np.float64)) + m.pos
            for m in geoms])
        lo, hi = points.min(axis=0), points.max(axis=0)
        largest = max(geoms, key=lambda m: len(m.vertices))
        out.append(BodyShape(body=body, center=(lo + hi) / 2, half_size=np.maximum((hi - lo) / 2, 0.005),
                             rgba=largest.rgba))
    return tuple(out)


@lru_cache(maxsize=2)
def _compiled(path: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(path)


@lru_cache(maxsize=8)
def load_robot(path: str, meshes: str = DEFAULT_MESHES) -> RobotModel:
    """The MJCF at ``path`` with its visual meshes at detail ``meshes``, cached per path and detail.

    Cached: a batch of episodes would otherwise reparse ~200k vertices and recompute normals each
    time. The MjModel (shared by the details) is only read; every logger makes its own MjData.
    """
    if meshes not in MESH_DETAILS:
        raise ValueError(f"unknown mesh detail {meshes!r}; expected one of {', '.join(MESH_DETAILS)}")
    model = _compiled(path)
    free = [j for j in range(model.njnt) if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]
    joints = {model.joint(j).name: int(model.jnt_qposadr[j]) for j in range(model.njnt)
              if int(model.jnt_type[j]) in _SCALAR_JOINTS}
    geoms = visual_mesh_geoms(model, cell=_DETAIL_CELL_M[meshes])
    return RobotModel(
        model=model,
        meshes=() if meshes == "none" else tuple(geoms),
        body_names=tuple(model.body(b).name for b in range(1, model.nbody)),
        joint_qpos=joints,
        root_qpos=int(model.jnt_qposadr[free[0]]) if free else None,
        detail=meshes,
        shapes=body_shapes(geoms),
    )
