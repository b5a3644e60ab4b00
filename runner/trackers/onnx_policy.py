"""One ONNX policy session, float32, single-threaded (one episode, or one batch of episodes, per core).

A policy exported with a free batch dimension runs many episodes' observations in one
``session.run`` (``run_batch``): the batch driver's saving. ONNX Runtime's CPU kernels
give each row of a batch the same float32 result as that row alone (checked on TWIST2
at batch sizes 1-16), so batching leaves records unchanged. A policy exported with batch 1
(the holosoma policies) is run once per episode.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort

from skillmotion_io.core.errors import AssetError


class OnnxPolicy:
    def __init__(self, path: Path, input_name: str | None = None, output_name: str | None = None) -> None:
        if not Path(path).is_file():
            raise AssetError(f"policy file not found: {path}", path=str(path))
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
        self.inputs = {i.name: i.shape for i in self.session.get_inputs()}
        self.input_name = input_name or next(iter(self.inputs))
        self.output_name = output_name or self.session.get_outputs()[0].name
        self.metadata = dict(self.session.get_modelmeta().custom_metadata_map)
        first = self.inputs[self.input_name][0] if self.inputs[self.input_name] else 1
        self.batched = not isinstance(first, int) or first != 1  # a symbolic (or >1) batch dimension

    def __call__(self, obs: np.ndarray, **extra: np.ndarray) -> np.ndarray:
        feeds = {self.input_name: obs.astype(np.float32)[None], **{k: v.astype(np.float32) for k, v in extra.items()}}
        return self.session.run([self.output_name], feeds)[0][0].astype(np.float64)

    def run_batch(self, obs: np.ndarray, **extra: np.ndarray) -> np.ndarray:
        """Actions (N, A) for observations (N, D) in one call (``extra`` inputs are (N, ...) too)."""
        feeds = {self.input_name: obs.astype(np.float32), **{k: v.astype(np.float32) for k, v in extra.items()}}
        return self.session.run([self.output_name], feeds)[0].astype(np.float64)
