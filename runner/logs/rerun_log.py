"""Stream one execution into a Rerun ``.rrd`` file: the robot, its reference as a ghost, and plots.

Why the recording looks the way it does:

* A dedicated ``rr.RecordingStream`` (never the global one) with a file sink, so several loggers
  can run in one process (parallel episodes, tests) and nothing ever spawns a viewer.
* ``close`` gives the SDK's resources back: the blueprint is sent through a stream that is
  disconnected afterwards (``send_blueprint``) and the closed stream's native state is freed
  (``release_orphaned_streams``). Without both, rerun-sdk 0.41 kept two threads and about one
  ``.rrd``'s worth of memory per episode for the life of the process (measured: 626 -> 1563 MiB
  RSS over 200 short episodes; ``bench/bench_memory.py``).
* Per-step data is buffered for ``chunk_steps`` steps and sent with ``send_columns``: one arrow
  chunk per entity and chunk instead of one ``rr.log`` per entity and step, which was measured
  about 200x slower. Only the current chunk is held, so memory does not grow with the episode.
  The arithmetic (reference kinematics, ghost instance poses) and the archetypes' ``.columns()``
  conversions are done once per chunk for all entities of a kind and sliced per entity
  (``rerun_figure.split_columns``): once per entity, they were most of the logger's cost.
* The robot is drawn from the model's own visual meshes at the detail asked for (``meshes``:
  ``full``, ``simplified`` (default), ``none``; ``rerun_meshes``), each mesh logged once (static)
  under ``robot/<body>/geom_<i>``; the time-varying ``Transform3D`` on ``robot/<body>`` is the
  world pose of the body from ``StepRecord.body_pos / body_quat``.
* The reference is drawn as a ghost that reuses the robot's meshes (an instance pose per geom
  and step, plus a translucent blue tint per body: the layout is ``rerun_figure``'s). Records do
  not carry the reference's body poses, so they are recomputed here by forward kinematics
  (``mj_kinematics`` on a private ``MjData``) of ``ref_root_pos / ref_root_quat / ref_q``.
  ``ghost=False`` leaves it out.
* Scalars (``joints/q/<joint>``, ``joints/ref/<joint>``, ``metrics/*``, ``contacts/*``) are on
  two timelines, ``time`` (a duration, s) and ``step`` (a sequence); events are ``TextLog``s
  under ``events``; the episode summary is a static markdown ``TextDocument`` under ``summary``
  (written with the header at ``open`` and replaced by header + result at ``close``, so a run
  that never closed still says what it was).
* Colours, the floor, the summary tables and the default blueprint that travels in the file are
  ``rerun_style``'s. Reading a recording back (what the tests do) is ``skillmotion_runner.logs.testing``; its
  readers and the names the viewer draws with stay importable from here.
"""

from __future__ import annotations

import uuid
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from skillmotion_runner.logs.rerun_figure import BodyPoses, SendFn, log_figure, send_figure, split_columns
from skillmotion_runner.logs.rerun_meshes import (
    DEFAULT_MESHES,
    DEFAULT_PROFILE,
    MESH_DETAILS,
    MeshGeom,
    RobotModel,
    load_robot,
    simplify_mesh,
    visual_mesh_geoms,
)
from skillmotion_runner.logs.rerun_style import (
    EVENT_LEVELS,
    FLOOR_HALF_SIZE,
    FLOOR_RGBA,
    GHOST_RGBA,
    KEY_JOINTS,
    Q_COLOR,
    REF_COLOR,
    cell,
    default_blueprint,
    is_scalar,
    part,
    rgba8,
    table,
)
from skillmotion_runner.records import EpisodeHeader, EpisodeRecord, Event, StepRecord


def send_blueprint(stream: rr.RecordingStream, blueprint: rrb.Blueprint) -> None:
    """``stream.send_blueprint(blueprint, make_active=True, make_default=True)``, without its leak.

    rerun-sdk 0.41's ``send_blueprint`` logs the blueprint into a private blueprint stream with a
    memory sink and never disconnects it: the sink and the stream keep each other alive, so every
    call leaves a ``RecordingStream`` thread, a batcher thread and the blueprint's data behind for
    the life of the process. This does the same steps (the same messages reach ``stream``) and
    disconnects the blueprint stream afterwards, which breaks the cycle. If the SDK's internals
    are not the ones this was written against, it falls back to the public call.
    """
    try:
        new_blueprint = rr.bindings.new_blueprint
        from_native = rr.RecordingStream._from_native
        send = rr.bindings.send_blueprint
        log_to_stream = blueprint.to_blueprint()._log_to_stream
    except AttributeError:  # pragma: no cover - another SDK version
        stream.send_blueprint(blueprint, make_active=True, make_default=True)
        return
    application_id = rr.get_application_id(recording=stream) or "skillmotion"
    bp_stream = from_native(new_blueprint(application_id=application_id, make_default=False,
                                          make_thread_default=False, default_enabled=True))
    try:
        bp_stream.set_time("blueprint", sequence=0)
        log_to_stream(bp_stream)
        storage = bp_stream.memory_recording().storage
        send(storage, True, True, recording=stream.to_native())
    finally:
        bp_stream.disconnect()
        del bp_stream


def release_orphaned_streams() -> None:
    """Free the SDK's state of every recording stream no Python object refers to any more.

    Dropping the last reference to a ``RecordingStream`` (after ``disconnect``) does not end its
    threads or free its buffers in rerun-sdk 0.41: the native stream waits in a queue that only
    ``rr.init`` empties. Streams still referenced (other loggers running) are untouched.
    """
    cleanup = getattr(rr.bindings, "flush_and_cleanup_orphaned_recordings", None)
    if cleanup is not None:
        cleanup()


@lru_cache(maxsize=8)
def _joint_series(names: tuple[str, ...]) -> tuple[tuple[str, rr.SeriesLines], ...]:
    """The joint plots' static styles, built once per process and joint list (building them cost
    more than logging them)."""
    out = []
    for name in names:
        out.append((f"joints/q/{part(name)}", rr.SeriesLines(colors=[Q_COLOR], names=[f"{name} q"])))
        out.append((f"joints/ref/{part(name)}", rr.SeriesLines(colors=[REF_COLOR], names=[f"{name} ref"],
                                                                widths=[1.0])))
    return tuple(out)


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return q[..., [1, 2, 3, 0]]


class RerunEpisodeLogger:
    """An ``EpisodeLogger`` that streams one episode into a Rerun recording at ``path``.

    ``model_path`` is the MJCF whose visual meshes draw the robot and whose kinematics place the
    reference ghost; by default the G1 model of the asset manager. ``meshes`` is their detail
    (``MESH_DETAILS``), ``ghost`` whether the reference is drawn. If no model can be loaded
    (``model_path=None`` and the asset is not available) the episode is still logged, with body
    frames drawn as points and without the ghost, rather than losing the run's plots.
    """

    def __init__(self, path: Path, *, model_path: Path | None = None, chunk_steps: int = 1000,
                 application_id: str = "skillmotion", meshes: str = DEFAULT_MESHES, ghost: bool = True) -> None:
        if chunk_steps < 1:
            raise ValueError(f"chunk_steps must be >= 1, got {chunk_steps}")
        if meshes not in MESH_DETAILS:
            raise ValueError(f"unknown mesh detail {meshes!r}; expected one of {', '.join(MESH_DETAILS)}")
        self.meshes = meshes
        self.ghost = ghost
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
        self._robot: RobotModel | None = None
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
        send_blueprint(stream, default_blueprint(header))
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
        level = EVENT_LEVELS.get(event.kind, "INFO")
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
                del stream
                release_orphaned_streams()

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

    def _resolve_robot(self) -> RobotModel | None:
        if self.model_path is not None:
            return load_robot(str(self.model_path), self.meshes)  # an explicit model that fails to load is an error
        try:
            from skillmotion_io.assets import robot_model_path

            return load_robot(str(robot_model_path(DEFAULT_PROFILE)), self.meshes)
        except Exception:  # no model means no meshes, not no recording
            return None

    def _prepare_kinematics(self, header: EpisodeHeader) -> None:
        robot = self._robot
        if robot is None or not self.ghost:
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
                                       colors=[rgba8(FLOOR_RGBA)], fill_mode=rr.components.FillMode.Solid),
                   static=True)
        robot = self._robot
        if robot is not None:
            # The robot's meshes only where the record has the body's pose; the ghost's poses come
            # from kinematics, so it has every body.
            log_figure(stream.log, robot, bodies=header.body_names, ghost=self._data is not None)
        else:
            for body in header.body_names:
                stream.log(f"robot/{part(body)}", rr.Points3D([[0.0, 0.0, 0.0]], radii=0.02), static=True)
        for entity, series in _joint_series(tuple(header.joint_names)):
            stream.log(entity, series, static=True)
        stream.log("summary", rr.TextDocument(self._summary(None), media_type=rr.MediaType.MARKDOWN), static=True)

    def _summary(self, record: EpisodeRecord | None) -> str:
        header = self._header
        parts = ["# Episode"]
        if header is not None:
            h = {k: v for k, v in header.to_dict().items() if is_scalar(v)}
            h["joints"] = len(header.joint_names)
            h["bodies"] = len(header.body_names)
            parts += ["## Header", table(h)]
        if record is None:
            parts += ["*Running, or the run did not close.*"]
            return "\n\n".join(parts)
        d = record.to_dict()
        parts += ["## Result", table({k: v for k, v in d.items() if is_scalar(v)})]
        if record.segments:
            rows = ["| segment | kind | completed | mean joint error |", "|---|---|---|---|"]
            rows += [f"| {cell(s.name)} | {cell(s.kind)} | {s.completed} | {cell(s.mean_joint_error)} |"
                     for s in record.segments]
            parts += ["## Segments", "\n".join(rows)]
        if record.logs:
            parts += ["## Logs", table(dict(record.logs))]
        return "\n\n".join(parts)

    def _reference_poses(self, records: list[StepRecord]) -> tuple[np.ndarray, np.ndarray]:
        """(N, nbody-1, 3) positions and (N, nbody-1, 4) w,x,y,z orientations of the reference.

        The configurations are assembled for the whole chunk at once; only ``mj_kinematics`` and
        reading its result back are per step.
        """
        robot, data = self._robot, self._data
        assert robot is not None and data is not None
        n, nb = len(records), robot.model.nbody - 1
        qpos = np.tile(self._qpos0, (n, 1))
        if robot.root_qpos is not None:
            a = robot.root_qpos
            qpos[:, a:a + 3] = np.stack([r.ref_root_pos for r in records])
            rq = np.stack([r.ref_root_quat for r in records]).astype(np.float64, copy=False)
            norm = np.linalg.norm(rq, axis=1, keepdims=True)
            qpos[:, a + 3:a + 7] = np.where(norm > 0, rq / np.where(norm > 0, norm, 1.0), (1.0, 0.0, 0.0, 0.0))
        qpos[:, self._ref_adr] = np.stack([r.ref_q for r in records])[:, self._ref_src]
        pos, quat = np.empty((n, nb, 3)), np.empty((n, nb, 4))
        model, kinematics = robot.model, mujoco.mj_kinematics
        for i in range(n):
            data.qpos[:] = qpos[i]
            kinematics(model, data)
            pos[i], quat[i] = data.xpos[1:], data.xquat[1:]
        return pos, quat

    def _flush_chunk(self, stream: rr.RecordingStream | None = None) -> None:
        records, self._buffer = self._buffer, []
        if not records:
            return
        stream = stream or self._require_open()
        header = self._header
        assert header is not None
        send: SendFn = stream.send_columns
        times = rr.TimeColumn("time", duration=np.array([r.time for r in records], dtype=np.float64))
        steps = rr.TimeColumn("step", sequence=np.array([r.step for r in records], dtype=np.int64))
        idx = [times, steps]

        body_pos = np.stack([r.body_pos for r in records])
        body_quat = _wxyz_to_xyzw(np.stack([r.body_quat for r in records]))
        ghost = None
        if self._data is not None and self._robot is not None:
            ref_pos, ref_quat = self._reference_poses(records)
            ghost = BodyPoses(self._robot.body_names, ref_pos, _wxyz_to_xyzw(ref_quat))
        send_figure(send, idx, self._robot, BodyPoses(header.body_names, body_pos, body_quat), ghost)

        q = np.stack([r.q for r in records]).astype(np.float64, copy=False)
        ref_q = np.stack([r.ref_q for r in records]).astype(np.float64, copy=False)
        names = header.joint_names
        if names:  # one Scalars.columns() call for all joints, q then ref (see split_columns)
            J, n = len(names), len(records)
            both = np.concatenate([q[:, :J].T, ref_q[:, :J].T]).reshape(-1)
            columns = split_columns(rr.Scalars.columns(scalars=both), 2 * J, n)
            for j, name in enumerate(names):
                send(f"joints/q/{part(name)}", idx, columns[j])
                send(f"joints/ref/{part(name)}", idx, columns[J + j])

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
        series = np.stack([np.asarray(v, dtype=np.float64) for v in metrics.values()]).reshape(-1)
        for entity, cols in zip(metrics, split_columns(rr.Scalars.columns(scalars=series), len(metrics), len(records))):
            send(entity, idx, cols)


__all__ = ["DEFAULT_MESHES", "DEFAULT_PROFILE", "FLOOR_HALF_SIZE", "FLOOR_RGBA", "GHOST_RGBA", "KEY_JOINTS",
           "MESH_DETAILS", "Q_COLOR", "REF_COLOR", "MeshGeom", "RerunEpisodeLogger", "default_blueprint",
           "simplify_mesh", "visual_mesh_geoms"]
