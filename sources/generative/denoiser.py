"""The denoiser network trained by :mod:`skillmotion_sources.generative.train` (torch; exported to ONNX for sampling)."""

from __future__ import annotations

from typing import Any

CHANNELS = (48, 64, 96)
EMB_DIM = 96


def build_model(num_labels: int, channels: tuple[int, ...] = CHANNELS, emb_dim: int = EMB_DIM) -> Any:
    """A 1-D temporal U-Net (60 -> 30 -> 15 frames, self-attention at 15) with FiLM conditioning.

    Conditioning is the sum of a sinusoidal timestep embedding and a learned label
    embedding; index ``num_labels`` is "no label" (classifier-free guidance). The layers are
    :mod:`skillmotion_sources.generative.unet`'s, imported here so that only training imports torch.
    """
    from skillmotion_sources.generative.unet import UNet

    return UNet(num_labels, channels, emb_dim)
