"""Generated motion as SkillMotion assets: a generative model is a motion source like a dataset.

A generator produces joint-space motion (joint positions and a root trajectory) for
a skill label; this module turns that into canonical 30 Hz assets and sends them
through the same admission gate as library clips. Nothing downstream can tell, and
need not care, that a motion was sampled rather than captured; provenance says so
(source kind ``generative``, the model file and its SHA-256, the label, the seed,
the sampler settings), and the gate decides what is usable. Generated motion is
never cleaned up before the gate: joints beyond the profile's limits are clipped
only by the gate's own repair (recorded as evidence), or quarantine the asset.

Any callable ``(label, n, seed) -> motions`` is a generator (:class:`Generator`); the
built-in :class:`DiffusionGenerator` samples the small label-conditioned motion
diffusion model under ``runner/sources/models`` (trained by
``python -m runner.sources.train_diffusion``) with onnxruntime and numpy, so sampling
needs no torch.

The model's per-frame representation (:func:`encode_motion`, :func:`decode_motion`)
is chosen so that every sample is a valid root trajectory by construction: joint
positions, root height, roll and pitch are absolute, but the root's planar velocity
(in the heading frame) and yaw rate are rates, integrated from the origin facing +x.
A window therefore has no absolute position or heading to get wrong, and any window
can be generated wherever the robot stands.
"""

from __future__ import annotations

import hashlib
import json
import time
import zlib
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from skillmotion_io.admission import TrackabilityCheck, admit, load_trackability_check
from skillmotion_io.build import make_asset, make_trajectory
from skillmotion_io.converters.resample import resample_linear, resample_quat, target_times
from skillmotion_io.errors import ConversionError, SkillMotionError, UsageError
from skillmotion_io.kinematics import kinematics_for
from skillmotion_io.library.batch import run_into_library
from skillmotion_io.model import CANONICAL_FPS, Provenance, SkillAsset, Trajectory
from skillmotion_io.model.execution import utc_now
from skillmotion_io.normalize import level_and_contacts
from skillmotion_io.profiles import CANONICAL_PROFILE, get_profile
from skillmotion_io.validation.codes import CODES, Severity
from skillmotion_io.version import LIBRARY_VERSION

CONVERTER = "skillmotion.generative"
SOURCE_KIND = "generative"
DEFAULT_MODEL_DIR = Path(__file__).with_name("models")
CARD_FILE = "skillmotion-diffusion.json"
CARD_FORMAT = "skillmotion.diffusion-card"

# -- the per-frame representation ------------------------------------------------------------------

NUM_JOINTS = 29
ROOT_FEATURES = ("root_height", "vx_heading", "vy_heading", "yaw_rate", "roll", "pitch")
FEATURE_NAMES = tuple(get_profile(CANONICAL_PROFILE).joint_names) + ROOT_FEATURES
NUM_FEATURES = len(FEATURE_NAMES)  # 35
H, VX, VY, WZ, ROLL, PITCH = range(NUM_JOINTS, NUM_FEATURES)


def _euler_zyx(quat_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Yaw, pitch, roll with q = Rz(yaw) Ry(pitch) Rx(roll) (the heading of ``rotations.yaw``)."""
    w, x, y, z = np.moveaxis(np.asarray(quat_wxyz, dtype=np.float64), -1, 0)
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    return yaw, pitch, roll


def _quat_zyx(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """w,x,y,z of Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=-1)


def encode_motion(joint_pos: np.ndarray, root_pos: np.ndarray, root_quat_wxyz: np.ndarray,
                  fps: float = CANONICAL_FPS) -> np.ndarray:
    """(T, 35) features of a motion: joints, root height, heading-frame planar velocity, yaw rate, roll, pitch.

    Rates are forward differences (frame t to t+1, the last frame repeats the one
    before), so :func:`decode_motion` inverts them exactly up to the start pose.
    """
    q = np.asarray(joint_pos, dtype=np.float64)
    pos = np.asarray(root_pos, dtype=np.float64)
    yaw, pitch, roll = _euler_zyx(root_quat_wxyz)
    T = q.shape[0]
    out = np.zeros((T, NUM_FEATURES))
    out[:, :NUM_JOINTS] = q
    out[:, H] = pos[:, 2]
    out[:, ROLL], out[:, PITCH] = roll, pitch
    if T >= 2:
        d = np.diff(pos[:, :2], axis=0) * fps
        c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
        out[:-1, VX] = c * d[:, 0] + s * d[:, 1]
        out[:-1, VY] = -s * d[:, 0] + c * d[:, 1]
        out[:-1, WZ] = np.angle(np.exp(1j * np.diff(yaw))) * fps
        out[-1, VX:WZ + 1] = out[-2, VX:WZ + 1]
    return out


def decode_motion(features: np.ndarray, fps: float = CANONICAL_FPS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint positions (T, 29), root positions (T, 3) and w,x,y,z quaternions (T, 4) of (T, 35) features.

    The root starts at the origin facing +x: yaw and planar position are the integrals
    of the yaw rate and of the heading-frame velocity (explicit Euler, the exact
    inverse of :func:`encode_motion`).
    """
    f = np.asarray(features, dtype=np.float64)
    T = f.shape[0]
    yaw = np.concatenate([[0.0], np.cumsum(f[:-1, WZ]) / fps])
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    step = np.stack([c * f[:-1, VX] - s * f[:-1, VY], s * f[:-1, VX] + c * f[:-1, VY]], axis=-1) / fps
    pos = np.zeros((T, 3))
    pos[1:, :2] = np.cumsum(step, axis=0)
    pos[:, 2] = f[:, H]
    quat = _quat_zyx(yaw, f[:, PITCH], f[:, ROLL])
    return f[:, :NUM_JOINTS].copy(), pos, quat


def _mirror_tables() -> tuple[np.ndarray, np.ndarray]:
    """Feature permutation and signs of the left-right mirror image (for training augmentation)."""
    names = list(FEATURE_NAMES)
    perm = np.arange(NUM_FEATURES)
    sign = np.ones(NUM_FEATURES)
    for i, n in enumerate(names):
        other = n.replace("left_", "@").replace("right_", "left_").replace("@", "right_")
        perm[i] = names.index(other)
        if any(k in n for k in ("_roll_", "_yaw_")):
            sign[i] = -1.0
    sign[[VY, WZ, ROLL]] = -1.0
    return perm, sign


MIRROR_PERM, MIRROR_SIGN = _mirror_tables()


def mirror_features(features: np.ndarray) -> np.ndarray:
    """The mirror image (x-z plane) of ``features`` (..., 35): left and right swapped, lateral signs flipped."""
    return np.asarray(features)[..., MIRROR_PERM] * MIRROR_SIGN


# -- the diffusion schedule (shared with training) ------------------------------------------------


def cosine_alphas_cumprod(num_steps: int, s: float = 0.008, max_beta: float = 0.999) -> np.ndarray:
    """ᾱ_t for t = 0..num_steps-1 of the cosine schedule (Nichol & Dhariwal 2021), betas capped at ``max_beta``."""
    t = np.arange(num_steps + 1, dtype=np.float64) / num_steps
    f = np.cos((t + s) / (1 + s) * np.pi / 2) ** 2
    betas = np.clip(1.0 - f[1:] / f[:-1], 0.0, max_beta)
    return np.cumprod(1.0 - betas)


def ddim_timesteps(num_train_steps: int, num_steps: int) -> np.ndarray:
    """The ``num_steps`` training timesteps DDIM visits, from the noisiest down to 0."""
    return np.unique(np.round(np.linspace(0, num_train_steps - 1, num_steps)).astype(np.int64))[::-1]


# -- generated motion and generators --------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class GeneratedMotion:
    """What a generator returns: joint-space motion at ``fps``, canonical joint order unless ``joint_names``.

    ``root_quat_wxyz`` may be None (upright, facing +x). ``details`` go into the
    asset's provenance (e.g. how this sample was drawn).
    """

    joint_pos: np.ndarray  # (T, J)
    root_pos: np.ndarray  # (T, 3) world, z up
    root_quat_wxyz: np.ndarray | None = None  # (T, 4)
    fps: float = CANONICAL_FPS
    joint_names: tuple[str, ...] | None = None
    details: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def coerce(cls, m: GeneratedMotion | Mapping[str, Any]) -> GeneratedMotion:
        """A :class:`GeneratedMotion` from itself or a mapping with the same keys."""
        if isinstance(m, GeneratedMotion):
            return m
        if not isinstance(m, Mapping) or "joint_pos" not in m or "root_pos" not in m:
            raise ConversionError("a generated motion needs joint_pos (T, 29) and root_pos (T, 3)")
        quat = m.get("root_quat_wxyz", m.get("root_quat"))
        return cls(joint_pos=np.asarray(m["joint_pos"]), root_pos=np.asarray(m["root_pos"]),
                   root_quat_wxyz=None if quat is None else np.asarray(quat), fps=float(m.get("fps", CANONICAL_FPS)),
                   joint_names=tuple(m["joint_names"]) if m.get("joint_names") is not None else None,
                   details=dict(m.get("details", {})))


@dataclass(frozen=True)
class GeneratorInfo:
    """Where a generator's motion comes from, for provenance: a model file is named and hashed."""

    name: str  # the asset id's second part and the provenance dataset
    model_file: Path | None = None
    licence: str | None = None
    details: dict[str, Any] = field(default_factory=dict)  # e.g. sampler settings, model card id

    @cached_property
    def sha256(self) -> str | None:
        return None if self.model_file is None else file_sha256(self.model_file)


@runtime_checkable
class Generator(Protocol):
    """A motion source: ``generator(label, n, seed)`` returns ``n`` motions of skill ``label``.

    The same arguments must give the same motions (asset ids and provenance promise
    it). ``info`` says what to record in provenance; ``labels`` which labels it knows.
    Plain callables are wrapped by :func:`as_generator`.
    """

    info: GeneratorInfo
    labels: tuple[str, ...]

    def __call__(self, label: str, n: int, seed: int) -> Sequence[GeneratedMotion | Mapping[str, Any]]: ...


@dataclass(frozen=True, eq=False)
class CallableGenerator:
    """A plain ``(label, n, seed) -> motions`` callable as a :class:`Generator`."""

    fn: Callable[[str, int, int], Sequence[GeneratedMotion | Mapping[str, Any]]]
    info: GeneratorInfo
    labels: tuple[str, ...] = ()

    def __call__(self, label: str, n: int, seed: int) -> Sequence[GeneratedMotion | Mapping[str, Any]]:
        return self.fn(label, n, seed)


def as_generator(source: Generator | Callable | str | Path | None, *, name: str | None = None,
                 labels: Iterable[str] = (), model_file: str | Path | None = None) -> Generator:
    """A :class:`Generator` from a generator, a callable, or a model directory/card (None: the built-in model).

    A callable without ``info`` is named ``name`` (default: its ``__name__``), and
    ``model_file``, when given, is hashed into provenance.
    """
    if source is None or isinstance(source, str | Path):
        return load_diffusion(source)
    if isinstance(source, Generator):
        return source
    if callable(source):
        info = GeneratorInfo(name=name or getattr(source, "__name__", "generator"),
                             model_file=Path(model_file) if model_file else None)
        return CallableGenerator(fn=source, info=info, labels=tuple(labels))
    raise UsageError(f"not a generator: {type(source).__name__}", field="generator")


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _label_seed(seed: int, label: str) -> np.random.SeedSequence:
    """Seeds per (seed, label): a label's samples do not depend on which other labels are drawn."""
    return np.random.SeedSequence([int(seed) & 0xFFFFFFFF, zlib.crc32(label.encode())])


class DiffusionGenerator:
    """The label-conditioned motion diffusion model: an ONNX denoiser and its JSON card, sampled by DDIM.

    The denoiser maps (x_t (B, 35, T) normalised features, t (B,) float timesteps,
    label (B,) int64) to the v-prediction; ``label == len(labels)`` is the
    unconditional index, used for classifier-free guidance. Sampling is numpy plus
    onnxruntime on one thread: the same (label, n, seed, guidance, steps) gives the
    same motions, and motion i does not depend on n.
    """

    def __init__(self, model_dir: str | Path | None = None, *, guidance: float | None = None,
                 steps: int | None = None) -> None:
        where = Path(model_dir) if model_dir is not None else DEFAULT_MODEL_DIR
        card_path = where / CARD_FILE if where.is_dir() else where
        try:
            self.card = json.loads(card_path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise UsageError(f"cannot read the model card: {exc}", path=str(card_path)) from None
        if self.card.get("format") != CARD_FORMAT:
            raise UsageError(f"not a diffusion model card (format is not {CARD_FORMAT!r})", path=str(card_path))
        self.card_path = card_path
        self.onnx_path = card_path.parent / self.card["files"]["onnx"]
        sampler = self.card["sampler"]
        self.guidance = float(sampler["guidance"] if guidance is None else guidance)
        self.steps = int(sampler["steps"] if steps is None else steps)
        if self.steps < 1:
            raise UsageError("DDIM needs at least one step", field="steps")
        self.labels = tuple(self.card["labels"])
        norm = self.card["normalisation"]
        self.mean = np.asarray(norm["mean"], dtype=np.float64)
        self.std = np.asarray(norm["std"], dtype=np.float64)
        self.window = int(self.card["window"]["frames"])
        self.fps = float(self.card["window"]["fps"])
        sched = self.card["schedule"]
        self.num_train_steps = int(sched["num_steps"])
        self.alphas_cumprod = cosine_alphas_cumprod(self.num_train_steps, float(sched["s"]),
                                                    float(sched["max_beta"]))
        details = {"model_card": self.card["id"], "guidance": self.guidance, "steps": self.steps,
                   "sampler": "ddim (eta 0)", "window_frames": self.window}
        self.info = GeneratorInfo(name=self.card.get("dataset", "skillmotion-diffusion"), model_file=self.onnx_path,
                                  licence=self.card.get("licence"), details=details)

    @cached_property
    def session(self) -> Any:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1  # sampling must not compete with simulation workers (and is deterministic)
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        return ort.InferenceSession(str(self.onnx_path), opts, providers=["CPUExecutionProvider"])

    def label_index(self, label: str) -> int:
        if label not in self.labels:
            raise UsageError(f"the model knows no label {label!r} (known: {', '.join(self.labels)})", field="labels")
        return self.labels.index(label)

    def _denoise(self, x: np.ndarray, t: int, label: int) -> np.ndarray:
        """The guided v-prediction for a batch at timestep ``t``."""
        B = x.shape[0]
        guided = self.guidance != 1.0
        xs = np.concatenate([x, x]) if guided else x
        labels = np.full(xs.shape[0], label, dtype=np.int64)
        if guided:
            labels[B:] = len(self.labels)  # the unconditional half
        ts = np.full(xs.shape[0], float(t), dtype=np.float32)
        v = self.session.run(None, {"x": xs.astype(np.float32), "t": ts, "label": labels})[0].astype(np.float64)
        return v[B:] + self.guidance * (v[:B] - v[B:]) if guided else v

    def sample(self, label: str, n: int, seed: int) -> np.ndarray:
        """``n`` denormalised feature windows (n, T, 35) of ``label``: DDIM (eta 0) from seeded noise."""
        idx = self.label_index(label)
        rng = np.random.default_rng(_label_seed(seed, label))
        x = rng.standard_normal((n, NUM_FEATURES, self.window))  # row-major: motion i's noise ignores n
        ab = self.alphas_cumprod
        ts = ddim_timesteps(self.num_train_steps, self.steps)
        for i, t in enumerate(ts):
            v = self._denoise(x, int(t), idx)
            a_t = ab[t]
            x0 = np.sqrt(a_t) * x - np.sqrt(1.0 - a_t) * v
            eps = np.sqrt(1.0 - a_t) * x + np.sqrt(a_t) * v
            a_prev = ab[ts[i + 1]] if i + 1 < len(ts) else 1.0
            x = np.sqrt(a_prev) * x0 + np.sqrt(1.0 - a_prev) * eps
        return np.transpose(x, (0, 2, 1)) * self.std + self.mean

    def __call__(self, label: str, n: int, seed: int) -> list[GeneratedMotion]:
        out = []
        for i, f in enumerate(self.sample(label, n, seed)):
            q, pos, quat = decode_motion(f, self.fps)
            out.append(GeneratedMotion(joint_pos=q, root_pos=pos, root_quat_wxyz=quat, fps=self.fps,
                                       details={"sample_index": i}))
        return out


@lru_cache(maxsize=4)
def _cached_diffusion(path: str, guidance: float | None, steps: int | None) -> DiffusionGenerator:
    return DiffusionGenerator(path, guidance=guidance, steps=steps)


def load_diffusion(model: str | Path | None = None, *, guidance: float | None = None,
                   steps: int | None = None) -> DiffusionGenerator:
    """The diffusion model in ``model`` (a directory or card; None: the built-in one), one per process."""
    return _cached_diffusion(str(Path(model) if model is not None else DEFAULT_MODEL_DIR), guidance, steps)


# -- generated motion to assets -------------------------------------------------------------------


def _slug(text: str) -> str:
    return "-".join("".join(ch if ch.isalnum() else " " for ch in text.lower()).split()) or "motion"


def asset_id(info: GeneratorInfo, label: str, seed: int, index: int) -> str:
    """Deterministic ids: a rerun with the same generator, label and seed replaces its assets."""
    return f"generative/{_slug(info.name)}/{_slug(label)}/seed{seed}-{index:03d}"


def _canonical_joints(m: GeneratedMotion) -> np.ndarray:
    names = get_profile(CANONICAL_PROFILE).joint_names
    q = np.asarray(m.joint_pos, dtype=np.float64)
    if q.ndim != 2:
        raise ConversionError(f"joint_pos must be (T, J), not {q.shape}")
    if m.joint_names is None:
        if q.shape[1] != len(names):
            raise ConversionError(f"joint_pos has {q.shape[1]} joints; the canonical G1 order has {len(names)} "
                                  "(or pass joint_names)")
        return q
    missing = [n for n in names if n not in m.joint_names]
    if missing:
        raise ConversionError(f"the generated motion lacks joints {', '.join(missing[:4])}")
    return q[:, [m.joint_names.index(n) for n in names]]


def to_asset(motion: GeneratedMotion | Mapping[str, Any], info: GeneratorInfo, *, label: str, seed: int,
             index: int) -> SkillAsset:
    """One generated motion as a canonical 30 Hz asset, levelled onto the floor, contacts inferred (not admitted).

    Joint values are kept as generated, even beyond the profile's limits: whether they
    may be repaired is the admission gate's decision, with evidence.
    """
    m = GeneratedMotion.coerce(motion)
    q = _canonical_joints(m)
    pos = np.asarray(m.root_pos, dtype=np.float64)
    T = q.shape[0]
    quat = (np.tile([1.0, 0.0, 0.0, 0.0], (T, 1)) if m.root_quat_wxyz is None
            else np.asarray(m.root_quat_wxyz, dtype=np.float64))
    if pos.shape != (T, 3) or quat.shape != (T, 4):
        raise ConversionError(f"root_pos {pos.shape} / root_quat {quat.shape} do not match {T} frames")
    if not (np.isfinite(q).all() and np.isfinite(pos).all() and np.isfinite(quat).all()):
        raise ConversionError("the generated motion has non-finite values")
    if abs(m.fps - CANONICAL_FPS) > 1e-9:
        times = target_times(T, m.fps, CANONICAL_FPS)
        q, pos, quat = (resample_linear(q, m.fps, times), resample_linear(pos, m.fps, times),
                        resample_quat(quat, m.fps, times))
    if q.shape[0] < 2:
        raise ConversionError("a generated motion needs at least two frames")
    names = get_profile(CANONICAL_PROFILE).joint_names
    traj = make_trajectory(fps=CANONICAL_FPS, joint_names=names, joint_pos=q, root_pos=pos, root_quat_wxyz=quat)
    traj, ground_facts = level_and_contacts(traj, kinematics_for(CANONICAL_PROFILE))
    prov = Provenance(
        source_kind=SOURCE_KIND, converter=CONVERTER, converter_version=LIBRARY_VERSION, dataset=info.name,
        original_file=info.model_file.name if info.model_file else None, original_sha256=info.sha256,
        licence=info.licence, created=utc_now(), source_fps=m.fps, source_frame_range=(0, T),
        details={"seed": seed, "label": label, "index": index, **info.details, **m.details, **ground_facts})
    return make_asset(asset_id=asset_id(info, label, seed, index), trajectory=traj, label=label, provenance=prov,
                      tags=("generated",))


def generate_assets(generator: Generator | Callable | str | Path | None = None, labels: Iterable[str] | None = None,
                    per_label: int = 8, seed: int = 0) -> list[SkillAsset]:
    """``per_label`` motions of each label (default: all the generator knows) as assets, not yet admitted.

    ``generator`` is a :class:`Generator`, a plain callable, a model directory, or None
    for the built-in diffusion model.
    """
    gen = as_generator(generator)
    chosen = list(labels) if labels else list(gen.labels)
    if not chosen:
        raise UsageError("no labels to generate: the generator declares none", field="labels")
    assets = []
    for label in chosen:
        motions = gen(label, per_label, seed)
        assets += [to_asset(m, gen.info, label=label, seed=seed, index=i) for i, m in enumerate(motions)]
    return assets


def admit_generated(asset: SkillAsset, trackability: TrackabilityCheck | None = None) -> SkillAsset:
    """The library's gate with motion checks: ground penetration, limits beyond repair quarantine; skating warns."""
    return admit(asset, motion=True, trackability=trackability)


# -- a generated set into a library ---------------------------------------------------------------


@lru_cache(maxsize=2)
def _trackability(name: str) -> TrackabilityCheck:
    return load_trackability_check(name)


@dataclass(frozen=True)
class AdmitJob:
    asset: SkillAsset
    trackability: str | None = None


@dataclass
class GeneratedResult:
    asset: SkillAsset
    seconds: float = 0.0


def run_admit_job(job: AdmitJob) -> GeneratedResult:
    """Admit one asset (in a worker process when there are several: the tracking check takes ~1 s)."""
    started = time.perf_counter()
    asset = admit_generated(job.asset, _trackability(job.trackability) if job.trackability else None)
    return GeneratedResult(asset=asset, seconds=time.perf_counter() - started)


def _reason_key(reason: str) -> str:
    """A reason without its measurements, to count alike ones (``SKM509 trajectory.root_pos``)."""
    return reason.split(":", 1)[0]


def _warnings(asset: SkillAsset) -> list[str]:
    """Warning codes of the gate's validation (foot skating SKM510, accelerations SKM511): kept, not fatal."""
    ev = [e for e in asset.execution.admission.evidence if e.check == "format_validation"]
    return [c for c in (ev[0].codes if ev else ()) if c in CODES and CODES[c].severity is Severity.WARNING]


@dataclass
class GeneratedReport:
    """What :func:`convert_generated` did: counts by status and label, reasons, warnings, per asset rows."""

    library: str
    seconds: float
    generator: dict[str, Any]
    results: list[GeneratedResult] = field(default_factory=list)
    failed: list[dict[str, str]] = field(default_factory=list)  # labels whose generation raised

    def counts(self) -> Counter:
        return Counter(r.asset.status for r in self.results)

    def to_dict(self) -> dict[str, Any]:
        c = self.counts()
        rows, by_label = [], {}
        for r in self.results:
            a = r.asset
            row: dict[str, Any] = {"id": a.id, "label": a.semantic.label, "status": a.status,
                                   "reasons": list(a.execution.admission.reasons), "warnings": _warnings(a),
                                   "seconds": round(r.seconds, 3)}
            tracking = [e for e in a.execution.admission.evidence if e.check == "physical_trackability"]
            if tracking:
                row["tracking"] = {"result": tracking[0].result, **tracking[0].measured}
            rows.append(row)
            by_label.setdefault(a.semantic.label, Counter())[a.status] += 1
        return {"library": self.library, "seconds": round(self.seconds, 3), "generator": self.generator,
                "motions": len(self.results), "admitted": c.get("admitted", 0), "repaired": c.get("repaired", 0),
                "quarantined": c.get("quarantined", 0), "failed": len(self.failed),
                "by_label": {k: dict(v) for k, v in by_label.items()},
                "reasons": dict(Counter(_reason_key(x) for r in self.results if r.asset.status == "quarantined"
                                        for x in r.asset.execution.admission.reasons)),
                "repairs": dict(Counter(e.check for r in self.results if r.asset.status == "repaired"
                                        for e in r.asset.execution.admission.evidence if e.result == "repaired")),
                "warnings": dict(Counter(w for row in rows for w in row["warnings"])),
                "failures": self.failed, "assets": rows}


def convert_generated(library: str | Path, *, per_label: int = 8, seed: int = 0,
                      trackability: str | None = None, workers: int = 1,
                      generator: Generator | Callable | str | Path | None = None,
                      labels: Iterable[str] | None = None, limit: int | None = None,
                      on_done: Callable[[GeneratedResult], None] | None = None) -> GeneratedReport:
    """Generate ``per_label`` motions per label, admit each and add it to ``library`` (as ``convert_rollouts``).

    Every asset goes through the library gate with motion checks (``trackability``
    names a registered physical check such as ``twist2``). Quarantined assets are
    stored too, with their reasons. ``limit`` keeps only the first motions (in label
    order, then index), e.g. to track-check a handful. ``workers > 1`` admits in
    processes. Ids are deterministic, so a rerun replaces.
    """
    started = time.perf_counter()
    if trackability:
        load_trackability_check(trackability)  # an unknown name is a usage error before any work
    gen = as_generator(generator)
    chosen = list(labels) if labels else list(gen.labels)
    report = GeneratedReport(library=str(library), seconds=0.0,
                             generator={"name": gen.info.name, "model_file": str(gen.info.model_file or ""),
                                        "sha256": gen.info.sha256, **gen.info.details, "seed": seed,
                                        "per_label": per_label, "labels": chosen})
    assets: list[SkillAsset] = []
    for label in chosen:
        try:
            assets += generate_assets(gen, [label], per_label, seed)
        except UsageError:
            raise
        except SkillMotionError as exc:
            report.failed.append({"label": label, "error": f"{exc.code} {exc.message}"})
    if limit is not None:
        assets = assets[:limit]
    jobs = [AdmitJob(asset=a, trackability=trackability) for a in assets]
    report.results = run_into_library(library, run_admit_job, jobs, assets_of=lambda r: [r.asset],
                                      workers=workers, on_done=on_done)
    order = {a.id: i for i, a in enumerate(assets)}
    report.results.sort(key=lambda r: order[r.asset.id])
    report.seconds = time.perf_counter() - started
    return report


def trajectory_features(traj: Trajectory) -> np.ndarray:
    """(T, 35) model features of a canonical trajectory (what training windows are cut from)."""
    return encode_motion(traj.joint_pos, traj.root_pos, traj.root_quat_wxyz(), traj.fps)


__all__ = ["CONVERTER", "DEFAULT_MODEL_DIR", "FEATURE_NAMES", "SOURCE_KIND", "CallableGenerator",
           "DiffusionGenerator", "GeneratedMotion", "GeneratedReport", "Generator", "GeneratorInfo",
           "admit_generated", "as_generator", "convert_generated", "decode_motion", "encode_motion",
           "generate_assets", "load_diffusion", "mirror_features", "to_asset", "trajectory_features"]
