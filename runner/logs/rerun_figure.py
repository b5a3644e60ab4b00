"""The robot and its reference ghost in a Rerun recording: each mesh logged once, the ghost an instance of it.

The episode logger and the viewer both draw through here, so a run's recording and its replay
have one layout (under the caller's prefix):

* ``robot/<body>``: a ``Transform3D`` per step, the body's world pose (bodies are flat children
  of ``robot`` because records carry world poses, not parent-relative ones).
* ``robot/<body>/geom_<i>``: the geom's static pose in its body and its static ``Mesh3D``, the
  recording's only copy of that mesh. With a ghost it also gets an ``InstancePoses3D`` per step:
  instance 0 is the robot (identity), instance 1 the reference's pose of the same geom expressed
  in this entity's frame. Rerun's mesh visualizer draws the mesh once per instance pose, so the
  ghost costs two poses per geom and step instead of a second copy of the meshes (the meshes are
  the bulk of a short recording; the poses grow with its length: see docs/replay.md's figures).
* ``reference/<body>``: a ``Transform3D`` per step, the reference's world pose, carrying a static
  translucent blue ellipsoid ``reference/<body>/shape``. Instancing shares the mesh's material
  (Rerun 0.41 has no per-instance colour for meshes and no way for one entity to draw another's
  mesh data), so the ghost's meshes have the robot's colours and the blue tint tells it apart.
* mesh detail ``none``: no mesh at all; ``robot/<body>/shape`` is a solid ellipsoid fitted to the
  body's meshes (``rerun_meshes.BodyShape``) and the ghost is its tinted ellipsoids alone.

A body the robot has no pose for (a record that tracks fewer bodies than the model has) keeps its
ghost meshes as their own copy under ``reference/<body>/geom_<i>``, tinted: nothing to instance.
The Rerun archetypes of a model's meshes are built once per process (``mesh_batches``) and
logged into every recording a process writes, so a batch does not re-encode them per episode.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr

from skillmotion_io.rotations import quat_conj, quat_mul, quat_rotate
from skillmotion_runner.logs.rerun_meshes import BodyShape, MeshGeom, RobotModel
from skillmotion_runner.logs.rerun_style import GHOST_RGBA, part, rgba8

LogFn = Callable[..., None]  # (entity, *archetypes, static=bool): RecordingStream.log or Recorder.log
SendFn = Callable[[str, Sequence[rr.TimeColumn], Any], None]  # (entity, index, columns)
ROBOT, GHOST = "robot", "reference"
TINT_SCALE = 1.15  # the ghost's ellipsoids slightly larger than the body's box: a halo around its meshes


@dataclass(frozen=True, eq=False)
class BodyPoses:
    """World poses of bodies over T frames: ``names[b]`` is at ``pos[:, b]`` turned by ``quat_xyzw[:, b]``."""

    names: tuple[str, ...]
    pos: np.ndarray  # (T, B, 3)
    quat_xyzw: np.ndarray  # (T, B, 4), Rerun's order

    def of(self, body: str) -> tuple[np.ndarray, np.ndarray]:
        b = self.names.index(body)
        return self.pos[:, b], self.quat_xyzw[:, b]


@lru_cache(maxsize=8)
def mesh_batches(robot: RobotModel) -> tuple[tuple[MeshGeom, rr.Transform3D, rr.Mesh3D], ...]:
    """Each mesh geom with its pose in its body and its ``Mesh3D``, encoded once per process and model."""
    return tuple((m, rr.Transform3D(translation=m.pos, quaternion=rr.Quaternion(xyzw=m.quat_xyzw)),
                  rr.Mesh3D(vertex_positions=m.vertices, triangle_indices=m.triangles, vertex_normals=m.normals,
                            albedo_factor=m.rgba))
                 for m in robot.meshes)


def _ellipsoid(shape: BodyShape, rgba: np.ndarray, scale: float = 1.0) -> rr.Ellipsoids3D:
    return rr.Ellipsoids3D(centers=[shape.center], half_sizes=[shape.half_size * scale], colors=[rgba],
                           fill_mode=rr.components.FillMode.Solid)


def log_figure(log: LogFn, robot: RobotModel, *, bodies: Collection[str] | None = None, ghost: bool = True,
               root: str = ROBOT, ghost_root: str = GHOST) -> None:
    """The static part: meshes (or shapes) of the robot's ``bodies`` (None: all) and the ghost's tint."""
    drawn = frozenset(robot.body_names if bodies is None else bodies)
    for entity, archetypes in _static_figure(robot, drawn, ghost, root, ghost_root):
        log(entity, *archetypes, static=True)


@lru_cache(maxsize=8)
def _static_figure(robot: RobotModel, drawn: frozenset[str], ghost: bool, root: str,
                   ghost_root: str) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    """``log_figure``'s entities and archetypes, built once per process and layout (as ``mesh_batches``)."""
    out: list[tuple[str, tuple[Any, ...]]] = []
    for m, local, mesh in mesh_batches(robot):
        if m.body in drawn:
            out.append((f"{root}/{part(m.body)}/geom_{m.geom}", (local, mesh)))
        elif ghost:  # nothing of the robot's to instance: the ghost's own copy, tinted
            out.append((f"{ghost_root}/{part(m.body)}/geom_{m.geom}", (local, rr.Mesh3D(
                vertex_positions=m.vertices, triangle_indices=m.triangles, vertex_normals=m.normals,
                albedo_factor=rgba8(GHOST_RGBA)))))
    if not robot.meshes:
        out += [(f"{root}/{part(s.body)}/shape", (_ellipsoid(s, s.rgba),)) for s in robot.shapes if s.body in drawn]
    if ghost:
        out += [(f"{ghost_root}/{part(s.body)}/shape", (_ellipsoid(s, rgba8(GHOST_RGBA), TINT_SCALE),))
                for s in robot.shapes]
    return tuple(out)


def ghost_instances(robot_pos: np.ndarray, robot_quat_xyzw: np.ndarray, ghost_pos: np.ndarray,
                    ghost_quat_xyzw: np.ndarray, geom_pos: np.ndarray,
                    geom_quat_xyzw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 3) translations and (..., 4) x,y,z,w rotations of the ghost's copy of a geom in the frame
    of the robot's (its entity's frame: the robot body's pose, then the geom's pose in the body).

    Vectorised over leading axes, e.g. (T, G) for T frames of G geoms, each geom's pose in its
    body (``geom_pos``, ``geom_quat_xyzw``) broadcast against its body's poses. With R the robot
    body's world pose, F the ghost body's and G the geom's in its body, the instance pose P
    satisfies R G P = F G, so P = G^-1 (R^-1 F) G.
    """
    qr, qf = robot_quat_xyzw[..., [3, 0, 1, 2]], ghost_quat_xyzw[..., [3, 0, 1, 2]]
    qg = np.broadcast_to(geom_quat_xyzw[..., [3, 0, 1, 2]], qr.shape)
    pg = np.broadcast_to(geom_pos, robot_pos.shape)
    q_d = quat_mul(quat_conj(qr), qf)
    p_d = quat_rotate(quat_conj(qr), ghost_pos - robot_pos)
    q_p = quat_mul(quat_mul(quat_conj(qg), q_d), qg)
    p_p = quat_rotate(quat_conj(qg), p_d + quat_rotate(q_d, pg) - pg)
    return p_p, q_p[..., [1, 2, 3, 0]]


class EntityColumn:
    """One entity's share of a component column built for many entities at once.

    It has the two methods ``send_columns`` reads of a ``ComponentColumn`` (descriptor and arrow
    array). An archetype's ``.columns()`` costs a few hundred microseconds of Python per call,
    most of a chunk's cost when called once per entity; one call for all entities and an arrow
    slice each gives the same arrays (type, values, partition) for a fraction of that.
    """

    def __init__(self, descriptor: Any, values: pa.Array, offsets: pa.Array) -> None:
        self._descriptor = descriptor
        self._array = pa.ListArray.from_arrays(offsets, values)

    def component_descriptor(self) -> Any:
        return self._descriptor

    def as_arrow_array(self) -> pa.Array:
        return self._array


def split_columns(columns: Any, entities: int, rows: int, per_row: int = 1) -> list[list[EntityColumn]]:
    """``columns`` (one archetype ``.columns()`` call over ``entities`` x ``rows`` x ``per_row``
    instances, entity-major) as each entity's columns: ``rows`` rows of ``per_row`` instances."""
    size = rows * per_row
    offsets = pa.array(np.arange(0, size + 1, per_row, dtype=np.int32))
    flat = [(c.component_descriptor(), c.component_batch.as_arrow_array()) for c in columns]
    # concat_arrays copies the slice into buffers of its own: a slice would carry the whole batch
    return [[EntityColumn(d, pa.concat_arrays([a.slice(k * size, size)]), offsets) for d, a in flat]
            for k in range(entities)]


def _by_body(a: np.ndarray) -> np.ndarray:
    """(T, B, k) float -> (B*T, k) float32, body-major: each body's rows one block."""
    return np.ascontiguousarray(a.transpose(1, 0, 2), dtype=np.float32).reshape(-1, a.shape[2])


def _send_transforms(send: SendFn, index: Sequence[rr.TimeColumn], prefix: str, poses: BodyPoses) -> None:
    T, B = poses.pos.shape[:2]
    if not B or not T:
        return
    columns = split_columns(rr.Transform3D.columns(translation=_by_body(poses.pos),
                                                   quaternion=_by_body(poses.quat_xyzw)), B, T)
    for name, cols in zip(poses.names, columns):
        send(f"{prefix}/{part(name)}", index, cols)


def send_figure(send: SendFn, index: Sequence[rr.TimeColumn], robot: RobotModel | None, poses: BodyPoses,
                ghost: BodyPoses | None = None, *, root: str = ROBOT, ghost_root: str = GHOST) -> None:
    """The per-step part, columnar: body transforms of the robot (and the ghost) and the ghost's instances.

    The arithmetic and the arrow conversion are done once for all bodies and geoms (once per
    geom was most of the cost); only the sends are per entity.
    """
    _send_transforms(send, index, root, poses)
    if ghost is None or robot is None:
        return
    _send_transforms(send, index, ghost_root, ghost)
    robot_at = {n: i for i, n in enumerate(poses.names)}
    ghost_at = {n: i for i, n in enumerate(ghost.names)}
    geoms = [m for m, _, _ in mesh_batches(robot) if m.body in robot_at and m.body in ghost_at]
    T = poses.pos.shape[0]
    if not geoms or not T:
        return
    r = [robot_at[m.body] for m in geoms]
    g = [ghost_at[m.body] for m in geoms]
    t, q = ghost_instances(poses.pos[:, r], poses.quat_xyzw[:, r], ghost.pos[:, g], ghost.quat_xyzw[:, g],
                           np.stack([m.pos for m in geoms]), np.stack([m.quat_xyzw for m in geoms]))
    G = len(geoms)
    # (G, T, 2 instances, k): instance 0 the robot (identity), instance 1 the ghost
    inst_t = np.zeros((G, T, 2, 3), dtype=np.float32)
    inst_q = np.zeros((G, T, 2, 4), dtype=np.float32)
    inst_q[:, :, 0, 3] = 1.0
    inst_t[:, :, 1] = t.transpose(1, 0, 2)
    inst_q[:, :, 1] = q.transpose(1, 0, 2)
    columns = split_columns(rr.InstancePoses3D.columns(translations=inst_t.reshape(-1, 3),
                                                       quaternions=inst_q.reshape(-1, 4)), G, T, per_row=2)
    for m, cols in zip(geoms, columns):
        send(f"{root}/{part(m.body)}/geom_{m.geom}", index, cols)
