"""Train the label-conditioned motion diffusion model of ``runner.sources.generative`` on a library.

    python -m runner.sources.train_diffusion --library LIB --out runner/sources/models [--steps N]
        [--minutes M] [--seed S]

Needs torch (``pip install 'skillmotion[torch]'``, CPU build) and is the only module
that does: the result is an ONNX denoiser plus a JSON card, sampled at run time with
onnxruntime and numpy. Training data are fixed-length windows cut from the library's
admitted and repaired assets, so the model only learns from motion that passed the
gate; the labels with the most windows form the vocabulary.

Reproducibility: one thread, deterministic algorithms and seeded generators for
everything random (batches, mirroring, label dropout, noise, timesteps), and a fixed
number of optimiser steps, so the same seed and data give the same weights on the
same torch build. ``--minutes`` is a wall-clock ceiling, not the budget: if it stops
training early the card says so (``stopped_by: time``) and the run is not
reproducible. The card records the command, the data hashes, the seed and every
parameter needed to sample.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import platform
import shlex
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from runner.sources.generative import (
    CARD_FILE,
    CARD_FORMAT,
    FEATURE_NAMES,
    NUM_FEATURES,
    cosine_alphas_cumprod,
    file_sha256,
    mirror_features,
    trajectory_features,
)

ONNX_FILE = "skillmotion-diffusion.onnx"
WINDOW_FRAMES = 60  # 2 s at 30 Hz
WINDOW_STRIDE = 10
MIN_WINDOWS = 25  # a label with fewer windows is too little to learn from
MAX_LABELS = 12
NUM_TRAIN_STEPS = 100
SCHEDULE_S = 0.008
MAX_BETA = 0.999
STD_FLOOR = 0.01  # features that barely move (wrists absent in a source) must not blow up when normalised
SAMPLER_STEPS = 20
GUIDANCE = 1.0  # the evaluation below: 2.0 quarantines twice as many motions for little label fidelity
EVAL_SETTINGS = ((1.0, 10), (1.0, 20), (1.5, 20), (2.0, 20))  # (guidance, DDIM steps) measured into the card
EVAL_PER_LABEL = 6
CHANNELS = (48, 64, 96)
EMB_DIM = 96
SMOOTH_LOSS = 3.0  # at 800 steps: jitter (2nd differences) 0.92 -> 0.26 (data 0.06), gate passes 6 -> 43 of 48


# -- data -----------------------------------------------------------------------------------------


@dataclass
class Windows:
    features: np.ndarray  # (N, T, F) float64, not normalised
    labels: np.ndarray  # (N,) int64 into vocabulary
    vocabulary: tuple[str, ...]
    assets: list[tuple[str, str]]  # sorted (asset id, content sha256) of the assets windows were cut from
    per_label: dict[str, dict[str, int]]
    licences: dict[str, str | None]  # dataset -> licence


def load_windows(library: Path, *, window: int = WINDOW_FRAMES, stride: int = WINDOW_STRIDE,
                 labels: list[str] | None = None, min_windows: int = MIN_WINDOWS,
                 max_labels: int = MAX_LABELS) -> Windows:
    """Windows of every admitted or repaired asset of the chosen labels (default: the most windows)."""
    from skillmotion_io.library.store import Library

    with Library(library) as lib:
        usable = sorted(i for i in lib.ids() if lib.entry(i).status in ("admitted", "repaired"))
        count: Counter = Counter()
        for i in usable:
            e = lib.entry(i)
            count[e.label] += max(0, (e.length - window) // stride + 1)
        if labels:
            unknown = [x for x in labels if not count.get(x)]
            if unknown:
                raise SystemExit(f"no windows of label(s) {unknown} in {library}")
            vocab = tuple(labels)
        else:  # most windows first, ties by name: a deterministic vocabulary
            ranked = sorted(count.items(), key=lambda kv: (-kv[1], kv[0]))
            vocab = tuple(k for k, v in ranked if v >= min_windows)[:max_labels]
        feats, labs, assets, licences = [], [], [], {}
        per_label: dict[str, dict[str, int]] = {k: {"assets": 0, "windows": 0} for k in vocab}
        for i in usable:
            e = lib.entry(i)
            if e.label not in vocab or e.length < window:
                continue
            asset = lib.get(i)
            f = trajectory_features(asset.trajectory)
            starts = range(0, f.shape[0] - window + 1, stride)
            feats += [f[s:s + window] for s in starts]
            labs += [vocab.index(e.label)] * len(starts)
            assets.append((i, asset.trajectory.content_sha256()))
            prov = asset.semantic.provenance
            licences[prov.dataset or "?"] = prov.licence
            per_label[e.label]["assets"] += 1
            per_label[e.label]["windows"] += len(starts)
    return Windows(features=np.stack(feats), labels=np.asarray(labs, dtype=np.int64), vocabulary=vocab,
                   assets=sorted(assets), per_label=per_label, licences=dict(sorted(licences.items())))


def data_hashes(data: Windows, mean: np.ndarray, std: np.ndarray) -> tuple[str, str]:
    """SHA-256 of the sorted (asset id, content checksum) pairs, and of the normalised windows with labels."""
    norm = np.ascontiguousarray(((data.features - mean) / std).astype(np.float32))
    assets = hashlib.sha256(json.dumps(data.assets, separators=(",", ":")).encode()).hexdigest()
    return assets, hashlib.sha256(norm.tobytes() + data.labels.tobytes()).hexdigest()


def normalisation(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-feature mean and std over the windows and their mirror images (training sees both)."""
    both = np.concatenate([features, mirror_features(features)]).reshape(-1, NUM_FEATURES)
    return both.mean(axis=0), np.maximum(both.std(axis=0), STD_FLOOR)


# -- the denoiser ---------------------------------------------------------------------------------


def build_model(num_labels: int, channels: tuple[int, ...] = CHANNELS, emb_dim: int = EMB_DIM) -> Any:
    """A 1-D temporal U-Net (60 -> 30 -> 15 frames, self-attention at 15) with FiLM conditioning.

    Conditioning is the sum of a sinusoidal timestep embedding and a learned label
    embedding; index ``num_labels`` is "no label" (classifier-free guidance).
    """
    import torch
    from torch import nn
    from torch.nn import functional as F

    class ResBlock(nn.Module):
        def __init__(self, cin: int, cout: int) -> None:
            super().__init__()
            self.n1, self.c1 = nn.GroupNorm(8, cin), nn.Conv1d(cin, cout, 3, padding=1)
            self.film = nn.Linear(emb_dim, 2 * cout)
            self.n2, self.c2 = nn.GroupNorm(8, cout), nn.Conv1d(cout, cout, 3, padding=1)
            self.skip = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()
            nn.init.zeros_(self.c2.weight)
            nn.init.zeros_(self.c2.bias)

        def forward(self, x: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
            h = self.c1(F.silu(self.n1(x)))
            scale, shift = self.film(emb).unsqueeze(-1).chunk(2, dim=1)
            h = self.c2(F.silu(self.n2(h) * (1 + scale) + shift))
            return self.skip(x) + h

    class Attention(nn.Module):
        """Plain self-attention over frames (written out: exports to any ONNX runtime)."""

        def __init__(self, c: int, heads: int = 4) -> None:
            super().__init__()
            self.heads = heads
            self.norm, self.qkv, self.out = nn.GroupNorm(8, c), nn.Conv1d(c, 3 * c, 1), nn.Conv1d(c, c, 1)
            nn.init.zeros_(self.out.weight)
            nn.init.zeros_(self.out.bias)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            B, C, T = x.shape
            q, k, v = self.qkv(self.norm(x)).reshape(B, 3, self.heads, C // self.heads, T).unbind(1)
            w = torch.softmax(torch.einsum("bhdt,bhds->bhts", q, k) / math.sqrt(C // self.heads), dim=-1)
            return x + self.out(torch.einsum("bhts,bhds->bhdt", w, v).reshape(B, C, T))

    class UNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            c0, c1, c2 = channels
            self.time_mlp = nn.Sequential(nn.Linear(64, emb_dim), nn.SiLU(), nn.Linear(emb_dim, emb_dim))
            self.label_emb = nn.Embedding(num_labels + 1, emb_dim)
            self.inp = nn.Conv1d(NUM_FEATURES, c0, 3, padding=1)
            self.d0, self.ds0 = ResBlock(c0, c0), nn.Conv1d(c0, c0, 3, stride=2, padding=1)
            self.d1, self.ds1 = ResBlock(c0, c1), nn.Conv1d(c1, c1, 3, stride=2, padding=1)
            self.d2 = ResBlock(c1, c2)
            self.m1, self.attn, self.m2 = ResBlock(c2, c2), Attention(c2), ResBlock(c2, c2)
            self.u2, self.us2 = ResBlock(2 * c2, c2), nn.Conv1d(c2, c2, 3, padding=1)
            self.u1, self.us1 = ResBlock(c2 + c1, c1), nn.Conv1d(c1, c1, 3, padding=1)
            self.u0 = ResBlock(c1 + c0, c0)
            self.out_norm, self.out = nn.GroupNorm(8, c0), nn.Conv1d(c0, NUM_FEATURES, 3, padding=1)
            nn.init.zeros_(self.out.weight)
            nn.init.zeros_(self.out.bias)

        def forward(self, x: torch.Tensor, t: torch.Tensor, label: torch.Tensor) -> torch.Tensor:
            half = 32
            freqs = torch.exp(-math.log(1000.0) * torch.arange(half, dtype=torch.float32) / half)
            arg = t.float()[:, None] * freqs[None, :]
            emb = self.time_mlp(torch.cat([torch.sin(arg), torch.cos(arg)], dim=1)) + self.label_emb(label)
            emb = F.silu(emb)
            h0 = self.d0(self.inp(x), emb)
            h1 = self.d1(self.ds0(h0), emb)
            h2 = self.d2(self.ds1(h1), emb)
            h = self.m2(self.attn(self.m1(h2, emb)), emb)
            h = self.u2(torch.cat([h, h2], dim=1), emb)
            h = self.us2(F.interpolate(h, scale_factor=2.0, mode="nearest"))
            h = self.u1(torch.cat([h, h1], dim=1), emb)
            h = self.us1(F.interpolate(h, scale_factor=2.0, mode="nearest"))
            h = self.u0(torch.cat([h, h0], dim=1), emb)
            return self.out(F.silu(self.out_norm(h)))

    return UNet()


# -- training -------------------------------------------------------------------------------------


def train(args: argparse.Namespace) -> dict[str, Any]:
    import copy

    import torch

    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    gen = torch.Generator().manual_seed(args.seed)

    data = load_windows(args.library, window=args.window, stride=args.stride,
                        labels=args.labels.split(",") if args.labels else None, min_windows=args.min_windows,
                        max_labels=args.max_labels)
    mean, std = normalisation(data.features)
    norm = ((data.features - mean) / std).astype(np.float32)  # (N, T, F)
    assets_sha, windows_sha = data_hashes(data, mean, std)
    L = len(data.vocabulary)
    print(f"{len(norm)} windows of {len(data.assets)} assets, {L} labels: "
          + ", ".join(f"{k} {v['windows']}" for k, v in data.per_label.items()), file=sys.stderr)

    # labels drawn with probability ~ sqrt(windows): rare skills are seen, dance does not drown them
    counts = np.bincount(data.labels, minlength=L).astype(np.float64)
    p_label = np.sqrt(counts) / np.sqrt(counts).sum()
    by_label = [np.nonzero(data.labels == k)[0] for k in range(L)]
    x_all = torch.from_numpy(np.ascontiguousarray(norm.transpose(0, 2, 1)))  # (N, F, T)
    x_mirror = torch.from_numpy(np.ascontiguousarray(
        ((mirror_features(data.features) - mean) / std).astype(np.float32).transpose(0, 2, 1)))
    ab = torch.from_numpy(cosine_alphas_cumprod(NUM_TRAIN_STEPS, SCHEDULE_S, MAX_BETA).astype(np.float32))

    model = build_model(L)
    ema = copy.deepcopy(model).eval()
    for p in ema.parameters():
        p.requires_grad_(False)
    params = sum(p.numel() for p in model.parameters())
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    warmup = min(200, args.steps // 10)

    def lr_at(step: int) -> float:
        if step < warmup:
            return args.lr * (step + 1) / warmup
        return args.lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * (step - warmup) / max(1, args.steps - warmup))))

    started = time.perf_counter()
    losses, v_losses, curve, stopped_by = [], [], [], "steps"
    for step in range(args.steps):
        if args.minutes and time.perf_counter() - started > args.minutes * 60:
            stopped_by = "time"
            break
        lab = rng.choice(L, size=args.batch, p=p_label)
        idx = np.array([by_label[k][rng.integers(len(by_label[k]))] for k in lab])
        mirrored = rng.random(args.batch) < 0.5
        x0 = torch.where(torch.from_numpy(mirrored)[:, None, None], x_mirror[idx], x_all[idx])
        cond = torch.from_numpy(np.where(rng.random(args.batch) < args.p_uncond, L, lab).astype(np.int64))
        t = torch.randint(0, NUM_TRAIN_STEPS, (args.batch,), generator=gen)
        noise = torch.randn(x0.shape, generator=gen)
        a = ab[t][:, None, None]
        xt = a.sqrt() * x0 + (1 - a).sqrt() * noise
        v_target = a.sqrt() * noise - (1 - a).sqrt() * x0
        v_hat = model(xt, t.float(), cond)
        v_loss = torch.mean((v_hat - v_target) ** 2)
        loss = v_loss
        if args.smooth_loss:  # the clean estimate's frame-to-frame changes, as MDM's velocity loss
            x0_hat = a.sqrt() * xt - (1 - a).sqrt() * v_hat
            loss = loss + args.smooth_loss * (torch.mean((x0_hat.diff(dim=2) - x0.diff(dim=2)) ** 2)
                                              + torch.mean((x0_hat.diff(n=2, dim=2) - x0.diff(n=2, dim=2)) ** 2))
        for g in opt.param_groups:
            g["lr"] = lr_at(step)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        decay = min(args.ema, (1 + step) / (10 + step))
        with torch.no_grad():
            for pe, pm in zip(ema.parameters(), model.parameters()):
                pe.mul_(decay).add_(pm.detach(), alpha=1 - decay)
        losses.append(loss.item())
        v_losses.append(v_loss.item())
        if (step + 1) % 100 == 0:
            curve.append([step + 1, round(float(np.mean(losses[-100:])), 5)])
            print(f"step {step + 1}/{args.steps} loss {curve[-1][1]:.4f} "
                  f"{time.perf_counter() - started:.0f} s", file=sys.stderr)
    steps_done = len(losses)
    wall = time.perf_counter() - started

    args.out.mkdir(parents=True, exist_ok=True)
    onnx_path = args.out / ONNX_FILE
    export_err = export_onnx(ema, L, onnx_path, rng)
    onnx_sha = file_sha256(onnx_path)
    command = "python -m runner.sources.train_diffusion " + " ".join(shlex.quote(a) for a in args.argv)
    return {
        "format": CARD_FORMAT, "version": 1, "id": f"skillmotion-diffusion-g1@{onnx_sha[:12]}",
        "dataset": "skillmotion-diffusion", "licence": None,
        "description": "Label-conditioned motion diffusion over 2 s windows of canonical Unitree G1 motion "
                       "(runner.sources.generative). Outputs go through the admission gate like any source.",
        "files": {"onnx": ONNX_FILE, "onnx_sha256": onnx_sha, "onnx_opset": 17},
        "labels": list(data.vocabulary), "unconditional_index": L,
        "window": {"frames": args.window, "fps": 30.0, "stride": args.stride},
        "representation": {
            "features": list(FEATURE_NAMES),
            "definition": "joint positions (rad, canonical order), root height (m), root planar velocity in the "
                          "heading frame (m/s, forward difference t->t+1), yaw rate (rad/s, forward difference), "
                          "root roll and pitch (rad, q = Rz(yaw) Ry(pitch) Rx(roll)); the last frame repeats the "
                          "previous rates. Decoding integrates from the origin facing +x.",
            "layout": "the denoiser takes (batch, features, frames)"},
        "normalisation": {"mean": [round(float(v), 7) for v in mean], "std": [round(float(v), 7) for v in std],
                          "over": "training windows and their mirror images", "std_floor": STD_FLOOR},
        "schedule": {"kind": "cosine", "num_steps": NUM_TRAIN_STEPS, "s": SCHEDULE_S, "max_beta": MAX_BETA,
                     "prediction": "v"},
        "sampler": {"kind": "ddim", "steps": SAMPLER_STEPS, "eta": 0.0, "guidance": GUIDANCE},
        "model": {"architecture": "1-D temporal U-Net, FiLM (timestep + label embedding), self-attention at 15 frames",
                  "channels": list(CHANNELS), "embedding_dim": EMB_DIM, "parameters": params},
        "training": {
            "command": command, "seed": args.seed, "steps": steps_done, "steps_planned": args.steps,
            "stopped_by": stopped_by, "batch": args.batch, "lr": args.lr, "optimiser": "AdamW (wd 1e-4), "
            "warmup then cosine to 0.1 lr, grad clip 1", "ema": args.ema, "p_uncond": args.p_uncond,
            "smooth_loss": args.smooth_loss,
            "augmentation": "left-right mirror, p 0.5", "label_sampling": "p ~ sqrt(windows per label)",
            "wall_time_s": round(wall, 1), "final_loss": round(float(np.mean(losses[-200:])), 5),
            "final_v_loss": round(float(np.mean(v_losses[-200:])), 5),
            "final_loss_definition": "mean training loss over the last 200 steps (normalised features): "
                                     "v-prediction MSE + smooth_loss x (MSE of the clean estimate's first and "
                                     "second frame differences); final_v_loss is the first term alone",
            "loss_curve": curve, "threads": 1, "deterministic_algorithms": True,
            "torch": torch.__version__, "python": platform.python_version(), "machine": platform.machine(),
            "onnx_max_abs_diff_vs_torch": export_err},
        "data": {
            "library": str(args.library), "assets": len(data.assets), "windows": int(len(norm)),
            "per_label": data.per_label, "statuses": ["admitted", "repaired"],
            "assets_sha256": assets_sha,
            "assets_sha256_definition": "sha256 of the compact JSON list of sorted [asset id, trajectory "
                                        "content_sha256] pairs",
            "windows_sha256": windows_sha,
            "windows_sha256_definition": "sha256 of the normalised float32 windows (N, T, F) C-order bytes "
                                         "followed by the int64 label indices",
            "training_data_licences": data.licences},
    }


def export_onnx(model: Any, num_labels: int, path: Path, rng: np.random.Generator) -> float:
    """Export the (EMA) denoiser with a dynamic batch and check onnxruntime agrees with torch."""
    import onnxruntime as ort
    import torch

    model.eval()
    x = torch.from_numpy(rng.standard_normal((3, NUM_FEATURES, WINDOW_FRAMES)).astype(np.float32))
    t = torch.tensor([0.0, 50.0, 99.0])
    lab = torch.tensor([0, num_labels - 1, num_labels], dtype=torch.int64)
    torch.onnx.export(model, (x, t, lab), str(path), input_names=["x", "t", "label"], output_names=["v"],
                      dynamic_axes={"x": {0: "batch"}, "t": {0: "batch"}, "label": {0: "batch"}, "v": {0: "batch"}},
                      opset_version=17, dynamo=False)
    with torch.no_grad():
        ref = model(x, t, lab).numpy()
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    got = sess.run(None, {"x": x.numpy(), "t": t.numpy(), "label": lab.numpy()})[0]
    return float(np.abs(got - ref).max())


def evaluate(model_dir: Path, data: Windows, seed: int = 0) -> list[dict[str, Any]]:
    """What the admission gate makes of samples under a few sampler settings, and whether they look like their label.

    Per setting: ``EVAL_PER_LABEL`` motions per label through ``admit(motion=True)``;
    label accuracy of a 1-nearest-neighbour classifier (per-feature mean and std over
    the window, normalised) against the training windows; and jitter, the mean
    absolute second difference of the normalised features (the data's is recorded).
    """
    from runner.sources.generative import DiffusionGenerator, admit_generated, generate_assets

    base = DiffusionGenerator(model_dir)

    def describe(x: np.ndarray) -> np.ndarray:
        z = (x - base.mean) / base.std
        return np.concatenate([z.mean(axis=1), z.std(axis=1)], axis=1)

    def jitter(x: np.ndarray) -> float:
        return float(np.mean(np.abs(np.diff(x, 2, axis=1)) / base.std))

    train_desc = describe(data.features)
    rows = []
    for guidance, steps in EVAL_SETTINGS:
        gen = DiffusionGenerator(model_dir, guidance=guidance, steps=steps)
        hits, samples = 0, []
        for k, label in enumerate(gen.labels):
            s = gen.sample(label, EVAL_PER_LABEL, seed)
            samples.append(s)
            d = ((describe(s)[:, None, :] - train_desc[None]) ** 2).sum(axis=-1)
            hits += int((data.labels[d.argmin(axis=1)] == k).sum())
        status = Counter(admit_generated(a).status for a in generate_assets(gen, None, EVAL_PER_LABEL, seed))
        n = EVAL_PER_LABEL * len(gen.labels)
        rows.append({"guidance": guidance, "steps": steps, "motions": n, "seed": seed,
                     **{k: status.get(k, 0) for k in ("admitted", "repaired", "quarantined")},
                     "label_1nn_accuracy": round(hits / n, 3), "jitter": round(jitter(np.concatenate(samples)), 4),
                     "data_jitter": round(jitter(data.features), 4)})
        print(f"guidance {guidance} steps {steps}: {rows[-1]}", file=sys.stderr)
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(prog="python -m runner.sources.train_diffusion", description=__doc__.split("\n")[0])
    p.add_argument("--library", type=Path, required=True, help="a library (admitted/repaired assets are used)")
    p.add_argument("--out", type=Path, required=True, help="directory for the ONNX denoiser and its card")
    p.add_argument("--steps", type=int, default=4000, help="optimiser steps (default 4000)")
    p.add_argument("--minutes", type=float, default=None, help="wall-clock ceiling; stopping early is recorded")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--ema", type=float, default=0.999)
    p.add_argument("--p-uncond", type=float, default=0.1, help="label dropout for classifier-free guidance")
    p.add_argument("--smooth-loss", type=float, default=SMOOTH_LOSS,
                   help=f"weight of the velocity + acceleration loss on the clean estimate (default {SMOOTH_LOSS})")
    p.add_argument("--labels", help="comma-separated labels (default: those with the most windows)")
    p.add_argument("--min-windows", type=int, default=MIN_WINDOWS)
    p.add_argument("--max-labels", type=int, default=MAX_LABELS)
    p.add_argument("--library-recipe", metavar="COMMAND",
                   help="how the library was built (recorded in the card; its data hashes check a rebuild)")
    p.add_argument("--evaluate-only", action="store_true",
                   help="only measure the model already in --out (sampler settings, gate) into its card")
    p.add_argument("--window", type=int, default=WINDOW_FRAMES, help=argparse.SUPPRESS)
    p.add_argument("--stride", type=int, default=WINDOW_STRIDE)
    args = p.parse_args(argv)
    if args.window != WINDOW_FRAMES:
        p.error("the U-Net halves the window twice and exports at 60 frames: keep --window 60")
    args.argv = argv
    card_path = args.out / CARD_FILE
    if args.evaluate_only:  # refresh the measurements of a trained model, not its weights
        card = json.loads(card_path.read_text())
        data = load_windows(args.library, window=args.window, stride=card["window"]["stride"],
                            labels=card["labels"])
        if data_hashes(data, *normalisation(data.features)) != (card["data"]["assets_sha256"],
                                                                 card["data"]["windows_sha256"]):
            raise SystemExit(f"{args.library} does not hold the data this model was trained on (data hashes)")
    else:
        card = train(args)
        card_path.write_text(json.dumps(card, indent=1) + "\n")
        data = load_windows(args.library, window=args.window, stride=args.stride, labels=card["labels"])
    if args.library_recipe:
        card["data"]["library_built_by"] = args.library_recipe
    card["sampler"]["evaluation"] = evaluate(args.out, data, args.seed)
    card["sampler"]["evaluated_by"] = "python -m runner.sources.train_diffusion " + " ".join(
        shlex.quote(a) for a in argv)
    card["sampler"]["evaluation_definition"] = evaluate.__doc__.split("\n\n")[1].replace("\n    ", " ").strip()
    card_path.write_text(json.dumps(card, indent=1) + "\n")
    if args.evaluate_only:
        return 0
    t = card["training"]
    print(f"wrote {args.out / ONNX_FILE} ({(args.out / ONNX_FILE).stat().st_size / 1e6:.2f} MB) and {CARD_FILE}: "
          f"{card['model']['parameters']} parameters, {t['steps']} steps in {t['wall_time_s']:.0f} s, "
          f"final loss {t['final_loss']:.4f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
