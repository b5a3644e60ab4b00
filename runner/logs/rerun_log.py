"""Stream one execution into a Rerun ``.rrd`` file: the robot, its reference as a ghost, and plots.

Why the recording looks the way it does:

* A dedicated ``rr.RecordingStream`` (never the global one) with a file sink, so several loggers
  can run in one process (parallel episodes, tests) and nothing ever spawns a viewer.
* Per-step data is buffered for ``chunk_steps`` steps and sent with ``send_columns``: one arrow
  chunk per entity and chunk instead of one ``rr.log`` per entity and step, which was measured
  about 200x slower. Only the current chunk is held, so memory does not grow with the episode.
* The robot is drawn from the model's own visual meshes, logged once (static) under
  ``robot/<body>/geom_<i>`` with the geom's pose in its body; the time-varying ``Transform3D`` on
  ``robot/<body>`` is the world pose of the body from ``StepRecord.body_pos / body_quat``. Bodies
  are flat children of ``robot`` because records carry world poses, not parent-relative ones.
* The reference is the same meshes, translucent, under ``reference/<body>/geom_<i>``. Records do
  not carry the reference's body poses, so they are recomputed here by forward kinematics
  (``mj_kinematics`` on a private ``MjData``) of ``ref_root_pos / ref_root_quat / ref_q``.
* Scalars (``joints/q/<joint>``, ``joints/ref/<joint>``, ``metrics/*``, ``contacts/*``) are on
  two timelines, ``time`` (a duration, s) and ``step`` (a sequence); events are ``TextLog``s
  under ``events``; the episode summary is a static markdown ``TextDocument`` under ``summary``
  (written with the header at ``open`` and replaced by header + result at ``close``, so a run
  that never closed still says what it was).
* A default blueprint (3D scene, q-vs-reference plots of the knees and hip pitches, tracking
  error, events and summary) travels in the file, so opening it needs no layout work.

The reader helpers at the bottom (``rrd_entity_paths``, ``rrd_row_counts``, ``rrd_column``,
``rrd_scalars``, ``rrd_transforms``, ``rrd_static``, ``rrd_has_blueprint``) use ``rerun.chunk.RrdReader``: rerun-sdk 0.41 has no
``rerun.dataframe`` module any more, and its DataFusion reader needs the optional ``datafusion``
package, whereas raw chunks are plain pyarrow. They stream the file chunk by chunk, so they
also read a file cut short by a killed run (no footer). Entity paths are Rerun's canonical form,
with a leading ``/``.
"""

from __future__ import annotations

import math
import uuid
from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import Chunk, RrdReader

from runner.records import EpisodeHeader, EpisodeRecord, Event, StepRecord

DEFAULT_PROFILE = "unitree_g1_29dof"  # the embodiment whose model is used when none is given
VISUAL_GROUP = 2  # mjlab's g1.xml puts its visual meshes in geom group 2 (collision: group 3)
GHOST_RGBA = (0.35, 0.65, 1.0, 0.3)  # translucent blue: distinct from the robot's grey/black
FLOOR_HALF_SIZE = (10.0, 10.0, 0.005)  # m; thin box whose top face is the z = 0 floor plane
FLOOR_RGBA = (0.55, 0.55, 0.55, 1.0)
KEY_JOINTS = ("left_hip_pitch_joint", "left_knee_joint", "right_hip_pitch_joint", "right_knee_joint")
Q_COLOR = (230, 120, 30)
REF_COLOR = (60, 130, 230)

# int(), not the enums: ``numpy_int in (enum, ...)`` is False even where ``numpy_int == enum`` holds.
_SCALAR_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))

# Event kinds that mean the episode went wrong; everything else is informational.
_EVENT_LEVELS = {"fall": "ERROR", "physics_failure": "ERROR", "end": "INFO", "seam": "INFO",
                 "segment_start": "INFO"}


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
class _RobotModel:
    model: mujoco.MjModel
    meshes: tuple[MeshGeom, ...]
    body_names: tuple[str, ...]  # bodies 1..nbody-1 (without "world")
    joint_qpos: dict[str, int]  # hinge/slide joint name -> qpos address
    root_qpos: int | None  # qpos address of the free joint, None for a fixed base


def _rgba8(rgba: Sequence[float]) -> np.ndarray:
    return np.clip(np.round(np.asarray(rgba, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)


def _vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    v = vertices.astype(np.float64)
    a, b, c = (v[triangles[:, k]] for k in range(3))
    face = np.cross(b - a, c - a)  # length = 2 x area: larger faces weigh more
    n = np.zeros_like(v)
    for k in range(3):
        for axis in range(3):
            n[:, axis] += np.bincount(triangles[:, k], weights=face[:, axis], minlength=len(v))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.where(length > 0, length, 1.0)).astype(np.float32)


MESH_CELL_M = 0.004  # vertex-clustering grid: the G1's STL meshes shrink 4x (197k -> 46k vertices)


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
            normals=_vertex_normals(vertices, triangles),
            pos=np.array(model.geom_pos[g], dtype=np.float64),
            quat_xyzw=np.array([x, y, z, w], dtype=np.float64),
            rgba=_rgba8(rgba),
        ))
    return out


@lru_cache(maxsize=4)
def _load_robot(path: str) -> _RobotModel:
    # Cached: a batch of episodes would otherwise reparse ~200k vertices and recompute normals each
    # time. The MjModel is only read; every logger makes its own MjData.
    model = mujoco.MjModel.from_xml_path(path)
    free = [j for j in range(model.njnt) if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]
    joints = {model.joint(j).name: int(model.jnt_qposadr[j]) for j in range(model.njnt)
              if int(model.jnt_type[j]) in _SCALAR_JOINTS}
    return _RobotModel(
        model=model,
        meshes=tuple(visual_mesh_geoms(model)),
        body_names=tuple(model.body(b).name for b in range(1, model.nbody)),
        joint_qpos=joints,
        root_qpos=int(model.jnt_qposadr[free[0]]) if free else None,
    )


def _part(name: str) -> str:
    return rr.escape_entity_path_part(name)


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return q[..., [1, 2, 3, 0]]


def _cell(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    return str(value).replace("|", "\\|").replace("\n", " ")


def _table(rows: dict[str, Any]) -> str:
    lines = ["| field | value |", "|---|---|"]
    lines += [f"| {k} | {_cell(v)} |" for k, v in rows.items()]
    return "\n".join(lines)


def _is_scalar(value: Any) -> bool:
    return value is None or isinstance(value, str | int | float | bool)


class RerunEpisodeLogger:
    """An ``EpisodeLogger`` that streams one episode into a Rerun recording at ``path``.

    ``model_path`` is the MJCF whose visual meshes draw the robot and whose kinematics place the
    reference ghost; by default the G1 model of the asset manager. If no model can be loaded
    (``model_path=None`` and the asset is not available) the episode is still logged, with body
    frames drawn as points and without the ghost, rather than losing the run's plots.
    """

    def __init__(self, path: Path, *, model_path: Path | None = None, chunk_steps: int = 1000,
                 application_id: str = "skillmotion") -> None:
        if chunk_steps < 1:
            raise ValueError(f"chunk_steps must be >= 1, got {chunk_steps}")
        self.path = Path(path)
        self.model_path = None if model_path is None else Path(model_path)
        self.chunk_steps = chunk_steps
        self.application_id = application_id
        self.recording_id = str(uuid.uuid4())
        self._stream: rr.RecordingStream | None = None
        self._closed = False
        self._buffer: list[StepRecord] = []
        self._last_step = 0
        self._header: EpisodeHeader | None = None
        self._robot: _RobotModel | None = None
        self._data: mujoco.MjData | None = None

    # -- EpisodeLogger -------------------------------------------------------------------------

    def open(self, header: EpisodeHeader) -> None:
        if self._stream is not None or self._closed:
            raise RuntimeError(f"{self.path}: a logger writes one episode; open() called again")
        self._header = header
        self._robot = self._resolve_robot()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        stream = rr.RecordingStream(self.application_id, recording_id=self.recording_id)
        stream.save(self.path)
        self._stream = stream  # from here on close() finalises the file, whatever fails below
        stream.send_recording_name(f"{header.asset} · {header.tracker} · seed {header.seed}")
        stream.send_blueprint(default_blueprint(header), make_active=True, make_default=True)
        self._prepare_kinematics(header)
        self._log_static(stream, header)

    def step(self, record: StepRecord) -> None:
        self._require_open()
        self._buffer.append(record)
        self._last_step = int(record.step)
        if len(self._buffer) >= self.chunk_steps:
            self._flush_chunk()

    def event(self, event: Event) -> None:
        stream = self._require_open()
        # Events are rare: one rr.log at the event's time, on both timelines. The step is the
        # latest one received (events follow the step they are about).
        stream.set_time("time", duration=float(event.time))
        stream.set_time("step", sequence=self._last_step)
        level = _EVENT_LEVELS.get(event.kind, "INFO")
        stream.log("events", rr.TextLog(f"{event.kind}: {event.text}", level=level))
        stream.reset_time()

    def close(self, record: EpisodeRecord) -> None:
        """Flush the last chunk, write the summary and finalise the file.

        A no-op when never opened or already closed. The stream is disconnected (which completes
        the ``.rrd``) even if the flush or the summary fails, so a runner may call this from its
        failure path with whatever record it has.
        """
        stream = self._stream
        self._stream, self._closed = None, True
        if stream is None:
            return
        try:
            try:
                self._flush_chunk(stream)
            finally:
                self._buffer.clear()
                stream.log("summary", rr.TextDocument(self._summary(record), media_type=rr.MediaType.MARKDOWN),
                           static=True)
        finally:
            try:
                stream.flush()
            finally:
                stream.disconnect()
                self._data = None

    # -- introspection -------------------------------------------------------------------------

    @property
    def buffered_steps(self) -> int:
        """Steps received but not yet sent: never more than ``chunk_steps - 1`` between calls."""
        return len(self._buffer)

    # -- internals -----------------------------------------------------------------------------

    def _require_open(self) -> rr.RecordingStream:
        if self._stream is None:
            state = "closed" if self._closed else "not opened"
            raise RuntimeError(f"{self.path}: logger is {state}")
        return self._stream

    def _resolve_robot(self) -> _RobotModel | None:
        if self.model_path is not None:
            return _load_robot(str(self.model_path))  # an explicit model that fails to load is an error
        try:
            from skillmotion_io.assets import robot_model_path

            return _load_robot(str(robot_model_path(DEFAULT_PROFILE)))
        except Exception:  # no model means no meshes, not no recording
            return None

    def _prepare_kinematics(self, header: EpisodeHeader) -> None:
        robot = self._robot
        if robot is None:
            return
        self._data = mujoco.MjData(robot.model)
        pairs = [(i, robot.joint_qpos[n]) for i, n in enumerate(header.joint_names) if n in robot.joint_qpos]
        self._ref_src = np.array([i for i, _ in pairs], dtype=np.int64)
        self._ref_adr = np.array([a for _, a in pairs], dtype=np.int64)
        self._qpos0 = robot.model.qpos0.copy()

    def _log_static(self, stream: rr.RecordingStream, header: EpisodeHeader) -> None:
        stream.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        hx, hy, hz = FLOOR_HALF_SIZE
        stream.log("floor", rr.Boxes3D(centers=[[0.0, 0.0, -hz]], half_sizes=[[hx, hy, hz]],
                                       colors=[_rgba8(FLOOR_RGBA)], fill_mode=rr.components.FillMode.Solid),
                   static=True)
        robot = self._robot
        tracked = set(header.body_names)
        if robot is not None:
            ghost = _rgba8(GHOST_RGBA)
            for m in robot.meshes:
                local = rr.Transform3D(translation=m.pos, quaternion=rr.Quaternion(xyzw=m.quat_xyzw))
                # The robot's meshes only where the record has the body's pose; the ghost's
                # poses come from kinematics, so it has every body.
                for root, color in (("robot", m.rgba), ("reference", ghost)):
                    if root == "robot" and m.body not in tracked:
                        continue
                    entity = f"{root}/{_part(m.body)}/geom_{m.geom}"
                    stream.log(entity, local, static=True)
                    stream.log(entity, rr.Mesh3D(vertex_positions=m.vertices, triangle_indices=m.triangles,
                                                 vertex_normals=m.normals, albedo_factor=color), static=True)
        else:
            for body in header.body_names:
                stream.log(f"robot/{_part(body)}", rr.Points3D([[0.0, 0.0, 0.0]], radii=0.02), static=True)
        for name in header.joint_names:
            stream.log(f"joints/q/{_part(name)}", rr.SeriesLines(colors=[Q_COLOR], names=[f"{name} q"]),
                       static=True)
            stream.log(f"joints/ref/{_part(name)}",
                       rr.SeriesLines(colors=[REF_COLOR], names=[f"{name} ref"], widths=[1.0]), static=True)
        stream.log("summary", rr.TextDocument(self._summary(None), media_type=rr.MediaType.MARKDOWN), static=True)

    def _summary(self, record: EpisodeRecord | None) -> str:
        header = self._header
        parts = ["# Episode"]
        if header is not None:
            h = {k: v for k, v in header.to_dict().items() if _is_scalar(v)}
            h["joints"] = len(header.joint_names)
            h["bodies"] = len(header.body_names)
            parts += ["## Header", _table(h)]
        if record is None:
            parts += ["*Running, or the run did not close.*"]
            return "\n\n".join(parts)
        d = record.to_dict()
        parts += ["## Result", _table({k: v for k, v in d.items() if _is_scalar(v)})]
        if record.segments:
            rows = ["| segment | kind | completed | mean joint error |", "|---|---|---|---|"]
            rows += [f"| {_cell(s.name)} | {_cell(s.kind)} | {s.completed} | {_cell(s.mean_joint_error)} |"
                     for s in record.segments]
            parts += ["## Segments", "\n".join(rows)]
        if record.logs:
            parts += ["## Logs", _table(dict(record.logs))]
        return "\n\n".join(parts)

    def _reference_poses(self, records: list[StepRecord]) -> tuple[np.ndarray, np.ndarray]:
        """(N, nbody-1, 3) positions and (N, nbody-1, 4) w,x,y,z orientations of the reference."""
        robot, data = self._robot, self._data
        assert robot is not None and data is not None
        n, nb = len(records), robot.model.nbody - 1
        pos, quat = np.empty((n, nb, 3)), np.empty((n, nb, 4))
        for i, r in enumerate(records):
            qpos = self._qpos0.copy()
            if robot.root_qpos is not None:
                a = robot.root_qpos
                qpos[a:a + 3] = r.ref_root_pos
                rq = np.asarray(r.ref_root_quat, dtype=np.float64)
                norm = np.linalg.norm(rq)
                qpos[a + 3:a + 7] = rq / norm if norm > 0 else (1.0, 0.0, 0.0, 0.0)
            qpos[self._ref_adr] = np.asarray(r.ref_q)[self._ref_src]
            data.qpos[:] = qpos
            mujoco.mj_kinematics(robot.model, data)
            pos[i], quat[i] = data.xpos[1:], data.xquat[1:]
        return pos, quat

    def _flush_chunk(self, stream: rr.RecordingStream | None = None) -> None:
        records, self._buffer = self._buffer, []
        if not records:
            return
        stream = stream or self._require_open()
        header = self._header
        assert header is not None
        send = stream.send_columns
        times = rr.TimeColumn("time", duration=np.array([r.time for r in records], dtype=np.float64))
        steps = rr.TimeColumn("step", sequence=np.array([r.step for r in records], dtype=np.int64))
        idx = [times, steps]

        body_pos = np.stack([r.body_pos for r in records]).astype(np.float32, copy=False)
        body_quat = _wxyz_to_xyzw(np.stack([r.body_quat for r in records])).astype(np.float32, copy=False)
        for b, name in enumerate(header.body_names):
            send(f"robot/{_part(name)}", idx,
                 rr.Transform3D.columns(translation=body_pos[:, b], quaternion=body_quat[:, b]))

        if self._robot is not None:
            ref_pos, ref_quat = self._reference_poses(records)
            ref_quat = _wxyz_to_xyzw(ref_quat)
            for b, name in enumerate(self._robot.body_names):
                send(f"reference/{_part(name)}", idx,
                     rr.Transform3D.columns(translation=ref_pos[:, b], quaternion=ref_quat[:, b]))

        q = np.stack([r.q for r in records]).astype(np.float64, copy=False)
        ref_q = np.stack([r.ref_q for r in records]).astype(np.float64, copy=False)
        for j, name in enumerate(header.joint_names):
            send(f"joints/q/{_part(name)}", idx, rr.Scalars.columns(scalars=q[:, j]))
            send(f"joints/ref/{_part(name)}", idx, rr.Scalars.columns(scalars=ref_q[:, j]))

        torque = np.stack([r.torque for r in records])
        contacts = np.stack([r.contacts for r in records]).astype(np.float64, copy=False)
        root = np.stack([r.root_pos for r in records])
        ref_root = np.stack([r.ref_root_pos for r in records])
        metrics = {
            "metrics/joint_error": np.abs(q - ref_q).mean(axis=1) if q.shape[1] else np.zeros(len(records)),
            "metrics/torque_abs_max": np.abs(torque).max(axis=1) if torque.shape[1] else np.zeros(len(records)),
            "metrics/root_error_m": np.linalg.norm(root[:, :2] - ref_root[:, :2], axis=1),
            "metrics/segment": np.array([r.segment for r in records], dtype=np.float64),
            "contacts/left": contacts[:, 0],
            "contacts/right": contacts[:, 1],
        }
        for entity, values in metrics.items():
            send(entity, idx, rr.Scalars.columns(scalars=values))


def default_blueprint(header: EpisodeHeader) -> rrb.Blueprint:
    """Scene on the left; q vs reference of the key joints, tracking error on the right.

    The key joints are the knees and hip pitches (the joints whose tracking decides whether a G1
    stays up); a model without them gets its first four joints instead.
    """
    keys = [j for j in KEY_JOINTS if j in header.joint_names] or list(header.joint_names[:4])
    joint_views = [
        rrb.TimeSeriesView(name=j.removesuffix("_joint"), origin="/joints",
                           contents=[f"/joints/q/{_part(j)}", f"/joints/ref/{_part(j)}"])
        for j in keys
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="Scene", origin="/",
                                  contents=["+ /robot/**", "+ /reference/**", "+ /floor"]),
                rrb.Tabs(rrb.TextLogView(name="Events", origin="/events"),
                         rrb.TextDocumentView(name="Summary", origin="/summary")),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                *joint_views,
                rrb.TimeSeriesView(name="Tracking error", origin="/metrics",
                                   contents=["/metrics/joint_error", "/metrics/root_error_m"]),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="time"),
    )


# -- reading back ----------------------------------------------------------------------------------


def _chunks(path: Path | str) -> Iterator[Chunk]:
    yield from RrdReader(path).stream()


def _entity(path: str) -> str:
    return path if path.startswith("/") else "/" + path


def rrd_entity_paths(path: Path | str) -> set[str]:
    """Every entity with data in the recording (``/robot/pelvis``, ...), properties excluded."""
    return {c.entity_path for c in _chunks(path) if not c.entity_path.startswith("/__properties")}


def rrd_row_counts(path: Path | str, index: str = "step") -> dict[str, int]:
    """Distinct values of timeline ``index`` per entity: rows actually logged over time."""
    seen: dict[str, set[int]] = defaultdict(set)
    for c in _chunks(path):
        if index in c.timeline_names:
            seen[c.entity_path].update(c.to_record_batch().column(index).cast(pa.int64()).to_pylist())
    return {k: len(v) for k, v in seen.items()}


def rrd_column(path: Path | str, entity: str, component: str,
               index: str = "step") -> tuple[np.ndarray, list[Any]]:
    """(index values, per-row values) of one component, e.g. ``"TextLog:text"``, in index order.

    Each value is the row's list of instances (one for everything this logger writes). ``index``
    ``"time"`` gives int64 nanoseconds.
    """
    entity = _entity(entity)
    ids: list[int] = []
    values: list[Any] = []
    for c in _chunks(path):
        if c.entity_path != entity or index not in c.timeline_names:
            continue
        batch = c.to_record_batch()
        if component not in batch.schema.names:
            continue
        ids += batch.column(index).cast(pa.int64()).to_pylist()
        values += batch.column(component).to_pylist()
    order = np.argsort(np.asarray(ids, dtype=np.int64), kind="stable")
    return np.asarray(ids, dtype=np.int64)[order], [values[i] for i in order]


def rrd_static(path: Path | str, entity: str, component: str) -> Any:
    """The last static value of a component (e.g. ``"TextDocument:text"``), None if never logged."""
    entity = _entity(entity)
    value = None
    for c in _chunks(path):
        if c.entity_path == entity and c.is_static:
            batch = c.to_record_batch()
            if component in batch.schema.names and batch.num_rows:
                value = batch.column(component).to_pylist()[-1]
    return value[0] if isinstance(value, list) and len(value) == 1 else value


def rrd_scalars(path: Path | str, entity: str, index: str = "step") -> tuple[np.ndarray, np.ndarray]:
    """(index values, scalars) of a ``Scalars`` entity, sorted by the index."""
    ids, values = rrd_column(path, entity, "Scalars:scalars", index)
    return ids, np.array([v[0] if v else np.nan for v in values], dtype=np.float64)


def rrd_transforms(path: Path | str, entity: str,
                   index: str = "step") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(index values, (N, 3) translations, (N, 4) x,y,z,w quaternions) of a ``Transform3D`` entity."""
    ids, trans = rrd_column(path, entity, "Transform3D:translation", index)
    ids_q, quats = rrd_column(path, entity, "Transform3D:quaternion", index)
    if not np.array_equal(ids, ids_q):
        raise ValueError(f"{entity}: translation and quaternion rows differ")
    t = np.array([v[0] for v in trans], dtype=np.float64).reshape(-1, 3)
    q = np.array([v[0] for v in quats], dtype=np.float64).reshape(-1, 4)
    return ids, t, q


def rrd_has_blueprint(path: Path | str) -> bool:
    """Whether the file carries a blueprint store (the layout the viewer opens with)."""
    return bool(RrdReader(path).blueprints())
