"""Train the label-conditioned motion diffusion model of :mod:`skillmotion_sources.generative` on a library.

    python -m skillmotion_sources.generative.train --library LIB --out sources/generative/models [--steps N]
        [--minutes M] [--seed S]

Needs torch (the ``gen`` extra: ``pip install 'skillmotion[gen]'``, CPU build; it pins
torch 2.13.0 and adds onnx for the export). Training, with the network in
:mod:`~skillmotion_sources.generative.denoiser`, is the only part of the package that does: the
result is an ONNX denoiser plus a JSON card, sampled at run time with onnxruntime and
numpy. The data (:mod:`~skillmotion_sources.generative.training_data`) are windows of the library's
admitted and repaired assets.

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

from skillmotion_io.checksums import file_sha256
from skillmotion_sources.generative.assets import admit_generated, generate_assets
from skillmotion_sources.generative.denoiser import CHANNELS, EMB_DIM, build_model
from skillmotion_sources.generative.diffusion import (
    CARD_FILE,
    CARD_FORMAT,
    DiffusionGenerator,
    cosine_alphas_cumprod,
)
from skillmotion_sources.generative.features import FEATURE_NAMES, NUM_FEATURES, mirror_features
from skillmotion_sources.generative.training_data import (
    MAX_LABELS,
    MIN_WINDOWS,
    STD_FLOOR,
    WINDOW_FRAMES,
    WINDOW_STRIDE,
    Windows,
    data_hashes,
    load_windows,
    normalisation,
)

MODULE = "skillmotion_sources.generative.train"
ONNX_FILE = "skillmotion-diffusion.onnx"
NUM_TRAIN_STEPS = 100
SCHEDULE_S = 0.008
MAX_BETA = 0.999
SAMPLER_STEPS = 20
GUIDANCE = 1.0  # the evaluation below: 2.0 quarantines twice as many motions for little label fidelity
EVAL_SETTINGS = ((1.0, 10), (1.0, 20), (1.5, 20), (2.0, 20))  # (guidance, DDIM steps) measured into the card
EVAL_PER_LABEL = 6
SMOOTH_LOSS = 3.0  # at 800 steps: jitter (2nd differences) 0.92 -> 0.26 (data 0.06), gate passes 6 -> 43 of 48


# -- training -------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TrainingRun:
    """What a finished training run recorded, for its card."""

    data: Windows
    mean: np.ndarray
    std: np.ndarray
    windows: int
    assets_sha: str
    windows_sha: str
    parameters: int
    steps_done: int
    stopped_by: str  # "steps" or "time"
    wall_s: float
    losses: list[float]
    v_losses: list[float]
    curve: list[list[float]]
    onnx_sha: str
    export_err: float
    torch_version: str


def learning_rate(step: int, lr: float, steps: int) -> float:
    """Linear warm-up over the first tenth of the steps (at most 200), then cosine down to 0.1 ``lr``."""
    warmup = min(200, steps // 10)
    if step < warmup:
        return lr * (step + 1) / warmup
    return lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * (step - warmup) / max(1, steps - warmup))))


def step_loss(model: Any, x0: Any, cond: Any, t: Any, noise: Any, ab: Any, smooth_loss: float) -> tuple[Any, Any]:
    """The training loss of one batch (v-prediction MSE, plus ``smooth_loss`` times the clean estimate's
    frame-difference errors, as MDM's velocity loss) and its v-prediction term alone."""
    import torch

    a = ab[t][:, None, None]
    xt = a.sqrt() * x0 + (1 - a).sqrt() * noise
    v_target = a.sqrt() * noise - (1 - a).sqrt() * x0
    v_hat = model(xt, t.float(), cond)
    v_loss = torch.mean((v_hat - v_target) ** 2)
    loss = v_loss
    if smooth_loss:
        x0_hat = a.sqrt() * xt - (1 - a).sqrt() * v_hat
        loss = loss + smooth_loss * (torch.mean((x0_hat.diff(dim=2) - x0.diff(dim=2)) ** 2)
                                     + torch.mean((x0_hat.diff(n=2, dim=2) - x0.diff(n=2, dim=2)) ** 2))
    return loss, v_loss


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
        loss, v_loss = step_loss(model, x0, cond, t, noise, ab, args.smooth_loss)
        for g in opt.param_groups:
            g["lr"] = learning_rate(step, args.lr, args.steps)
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
    wall = time.perf_counter() - started

    args.out.mkdir(parents=True, exist_ok=True)
    onnx_path = args.out / ONNX_FILE
    export_err = export_onnx(ema, L, onnx_path, rng)
    return model_card(args, TrainingRun(
        data=data, mean=mean, std=std, windows=int(len(norm)), assets_sha=assets_sha, windows_sha=windows_sha,
        parameters=params, steps_done=len(losses), stopped_by=stopped_by, wall_s=wall, losses=losses,
        v_losses=v_losses, curve=curve, onnx_sha=file_sha256(onnx_path), export_err=export_err,
        torch_version=torch.__version__))


def model_card(args: argparse.Namespace, run: TrainingRun) -> dict[str, Any]:
    """The JSON card beside the ONNX file: everything needed to sample, and how the weights were made."""
    data, mean, std, L = run.data, run.mean, run.std, len(run.data.vocabulary)
    onnx_sha, losses, v_losses = run.onnx_sha, run.losses, run.v_losses
    command = f"python -m {MODULE} " + " ".join(shlex.quote(a) for a in args.argv)
    return {
        "format": CARD_FORMAT, "version": 1, "id": f"skillmotion-diffusion-g1@{onnx_sha[:12]}",
        "dataset": "skillmotion-diffusion", "licence": None,
        "description": "Label-conditioned motion diffusion over 2 s windows of canonical Unitree G1 motion "
                       "(skillmotion_sources.generative). Outputs go through the admission gate like any source.",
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
                  "channels": list(CHANNELS), "embedding_dim": EMB_DIM, "parameters": run.parameters},
        "training": {
            "command": command, "seed": args.seed, "steps": run.steps_done, "steps_planned": args.steps,
            "stopped_by": run.stopped_by, "batch": args.batch, "lr": args.lr, "optimiser": "AdamW (wd 1e-4), "
            "warmup then cosine to 0.1 lr, grad clip 1", "ema": args.ema, "p_uncond": args.p_uncond,
            "smooth_loss": args.smooth_loss,
            "augmentation": "left-right mirror, p 0.5", "label_sampling": "p ~ sqrt(windows per label)",
            "wall_time_s": round(run.wall_s, 1), "final_loss": round(float(np.mean(losses[-200:])), 5),
            "final_v_loss": round(float(np.mean(v_losses[-200:])), 5),
            "final_loss_definition": "mean training loss over the last 200 steps (normalised features): "
                                     "v-prediction MSE + smooth_loss x (MSE of the clean estimate's first and "
                                     "second frame differences); final_v_loss is the first term alone",
            "loss_curve": run.curve, "threads": 1, "deterministic_algorithms": True,
            "torch": run.torch_version, "python": platform.python_version(), "machine": platform.machine(),
            "onnx_max_abs_diff_vs_torch": run.export_err},
        "data": {
            "library": str(args.library), "assets": len(data.assets), "windows": run.windows,
            "per_label": data.per_label, "statuses": ["admitted", "repaired"],
            "assets_sha256": run.assets_sha,
            "assets_sha256_definition": "sha256 of the compact JSON list of sorted [asset id, trajectory "
                                        "content_sha256] pairs",
            "windows_sha256": run.windows_sha,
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


def require_torch() -> None:
    """Training needs torch; without it, name the extra that installs it (exit 2) rather than fail mid-way."""
    import importlib.util

    if importlib.util.find_spec("torch") is None:
        print("training the diffusion model needs torch: pip install 'skillmotion[gen]'", file=sys.stderr)
        raise SystemExit(2)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(prog=f"python -m {MODULE}", description=__doc__.split("\n")[0])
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
        require_torch()
        card = train(args)
        card_path.write_text(json.dumps(card, indent=1) + "\n")
        data = load_windows(args.library, window=args.window, stride=args.stride, labels=card["labels"])
    if args.library_recipe:
        card["data"]["library_built_by"] = args.library_recipe
    card["sampler"]["evaluation"] = evaluate(args.out, data, args.seed)
    card["sampler"]["evaluated_by"] = f"python -m {MODULE} " + " ".join(
        shlex.quote(a) for a in argv)
    card["sampler"]["evaluation_definition"] = (evaluate.__doc__ or "").split("\n\n")[1].replace("\n    ", " ").strip()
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
