"""The built-in generator: a small label-conditioned motion diffusion model, sampled by DDIM.

The model is an ONNX denoiser with a JSON card under ``models/`` (trained by
``python -m skillmotion_sources.generative.train``, which needs torch). Sampling here is
onnxruntime and numpy on one thread, so it needs no torch and is deterministic; the
noise schedule is shared with training.
"""

from __future__ import annotations

import json
import zlib
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from skillmotion_io.core.errors import UsageError
from skillmotion_sources.generative.features import NUM_FEATURES, decode_motion
from skillmotion_sources.generative.generator import GeneratedMotion, GeneratorInfo

DEFAULT_MODEL_DIR = Path(__file__).with_name("models")
CARD_FILE = "skillmotion-diffusion.json"
CARD_FORMAT = "skillmotion.diffusion-card"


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


# -- sampling -------------------------------------------------------------------------------------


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

