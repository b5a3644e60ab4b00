"""The denoiser's layers: a 1-D temporal U-Net (60 -> 30 -> 15 frames, self-attention at 15) with FiLM.

Imports torch, so only training imports it (through :func:`skillmotion_sources.generative.denoiser.build_model`);
sampling runs the exported ONNX graph.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from skillmotion_sources.generative.features import NUM_FEATURES


def zero_init(conv: nn.Conv1d) -> None:
    """Start a residual branch at zero (weight and bias), so each block begins as the identity."""
    nn.init.zeros_(conv.weight)
    if conv.bias is not None:
        nn.init.zeros_(conv.bias)


class ResBlock(nn.Module):
    def __init__(self, cin: int, cout: int, emb_dim: int) -> None:
        super().__init__()
        self.n1, self.c1 = nn.GroupNorm(8, cin), nn.Conv1d(cin, cout, 3, padding=1)
        self.film = nn.Linear(emb_dim, 2 * cout)
        self.n2, self.c2 = nn.GroupNorm(8, cout), nn.Conv1d(cout, cout, 3, padding=1)
        self.skip = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()
        zero_init(self.c2)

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
        zero_init(self.out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, C, T = x.shape
        q, k, v = self.qkv(self.norm(x)).reshape(B, 3, self.heads, C // self.heads, T).unbind(1)
        w = torch.softmax(torch.einsum("bhdt,bhds->bhts", q, k) / math.sqrt(C // self.heads), dim=-1)
        return x + self.out(torch.einsum("bhts,bhds->bhdt", w, v).reshape(B, C, T))


class UNet(nn.Module):
    """Conditioned on the sum of a sinusoidal timestep embedding and a learned label embedding; label
    index ``num_labels`` is "no label" (classifier-free guidance)."""

    def __init__(self, num_labels: int, channels: tuple[int, ...], emb_dim: int) -> None:
        super().__init__()
        c0, c1, c2 = channels
        self.time_mlp = nn.Sequential(nn.Linear(64, emb_dim), nn.SiLU(), nn.Linear(emb_dim, emb_dim))
        self.label_emb = nn.Embedding(num_labels + 1, emb_dim)
        self.inp = nn.Conv1d(NUM_FEATURES, c0, 3, padding=1)
        self.d0, self.ds0 = ResBlock(c0, c0, emb_dim), nn.Conv1d(c0, c0, 3, stride=2, padding=1)
        self.d1, self.ds1 = ResBlock(c0, c1, emb_dim), nn.Conv1d(c1, c1, 3, stride=2, padding=1)
        self.d2 = ResBlock(c1, c2, emb_dim)
        self.m1, self.attn, self.m2 = ResBlock(c2, c2, emb_dim), Attention(c2), ResBlock(c2, c2, emb_dim)
        self.u2, self.us2 = ResBlock(2 * c2, c2, emb_dim), nn.Conv1d(c2, c2, 3, padding=1)
        self.u1, self.us1 = ResBlock(c2 + c1, c1, emb_dim), nn.Conv1d(c1, c1, 3, padding=1)
        self.u0 = ResBlock(c1 + c0, c0, emb_dim)
        self.out_norm, self.out = nn.GroupNorm(8, c0), nn.Conv1d(c0, NUM_FEATURES, 3, padding=1)
        zero_init(self.out)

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
