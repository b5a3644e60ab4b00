"""Training data for the diffusion model: fixed-length feature windows cut from a library's usable assets.

Only admitted and repaired assets are used, so the model learns only from motion that
passed the gate; the labels with the most windows form the vocabulary. The hashes
recorded in the model card (:func:`data_hashes`) let a rebuilt library be checked
against the data a model was trained on. numpy only: no torch.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skillmotion_sources.generative.features import NUM_FEATURES, mirror_features, trajectory_features

WINDOW_FRAMES = 60  # 2 s at 30 Hz
WINDOW_STRIDE = 10
MIN_WINDOWS = 25  # a label with fewer windows is too little to learn from
MAX_LABELS = 12
STD_FLOOR = 0.01  # features that barely move (wrists absent in a source) must not blow up when normalised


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
