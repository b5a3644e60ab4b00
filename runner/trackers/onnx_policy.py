"""One ONNX policy session, batch 1, float32, single-threaded (one episode per core)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort

from skillmotion_io.errors import AssetError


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

    def __call__(self, obs: np.ndarray, **extra: np.ndarray) -> np.ndarray:
        feeds = {self.input_name: obs.astype(np.float32)[None], **{k: v.astype(np.float32) for k, v in extra.items()}}
        return self.session.run([self.output_name], feeds)[0][0].astype(np.float64)
