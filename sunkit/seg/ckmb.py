"""CKMB: C3k2 whose inner blocks are MBConv with channel attention (a port of the MBLA-YOLO paper's description).

MBConv (MobileNetV2 / EfficientNet): 1x1 expansion (BN, SiLU) -> depthwise 3x3 (BN, SiLU) -> channel
attention on the expanded width -> linear 1x1 projection (BN) -> Dropout2d -> residual.

Channel attention options (``attn``):

- ``"ese"``: effective SE (VoVNetV2): global average pool -> 1x1 conv C->C (bias) -> hard-sigmoid gate.
- ``"ca"``: same layout with a sigmoid gate.
- ``"se"``: classic SE: pool -> 1x1 C->s (bias, SiLU) -> 1x1 s->C (bias) -> sigmoid, ``s = int(0.25 c_in)``
  where ``c_in`` is the MBConv *input* width (EfficientNet convention).
- ``"none"``: no attention.

Global average pooling is the functional ``x.mean((2, 3))`` (the convention behind the spec's measurements),
so the reference FLOP convention counts it as free; this reproduces the spec's 10.398 / 10.028 GFLOPs.

The spec's best fit (all eight C3k2 positions, expansion 4, eSE) gives 3,127,715 fused parameters for
nc=1, matching the paper's 3.12 M when truncated.
"""

from __future__ import annotations

from functools import partial

import torch
from torch import nn

from sunkit.seg.blocks import C3k2, Conv

__all__ = [
    "ATTN_TYPES",
    "EffectiveSE",
    "ChannelAttention",
    "SqueezeExcite",
    "MBConv",
    "CKMB",
    "make_attention",
]

#: Accepted values of the ``attn`` option.
ATTN_TYPES = ("ese", "ca", "se", "none")


class EffectiveSE(nn.Module):
    """eSE: ``x * hardsigmoid(fc(avgpool(x)))`` with one full C->C 1x1 conv (bias).

    Shapes: ``(B, C, H, W) -> (B, C, H, W)``.
    """

    def __init__(self, c: int) -> None:
        super().__init__()
        self.fc = nn.Conv2d(c, c, 1, bias=True)
        self.gate = nn.Hardsigmoid()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.gate(self.fc(x.mean((2, 3), keepdim=True)))


class ChannelAttention(EffectiveSE):
    """Like :class:`EffectiveSE` but with a sigmoid gate."""

    def __init__(self, c: int) -> None:
        super().__init__(c)
        self.gate = nn.Sigmoid()


class SqueezeExcite(nn.Module):
    """Classic squeeze-excitation: pool -> 1x1 C->s (SiLU) -> 1x1 s->C -> sigmoid -> scale.

    Parameters
    ----------
    c : int
        Channels of the attended tensor.
    c_squeeze : int
        Squeezed width ``s`` (at least 1).
    """

    def __init__(self, c: int, c_squeeze: int) -> None:
        super().__init__()
        s = max(1, c_squeeze)
        self.reduce = nn.Conv2d(c, s, 1, bias=True)
        self.act = nn.SiLU(inplace=True)
        self.expand = nn.Conv2d(s, c, 1, bias=True)
        self.gate = nn.Sigmoid()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.gate(self.expand(self.act(self.reduce(x.mean((2, 3), keepdim=True)))))


def make_attention(attn: str, c: int, *, c_in: int, se_ratio: float = 0.25) -> nn.Module:
    """Build the channel attention called ``attn`` for ``c`` channels (``c_in``: MBConv input width)."""
    if attn == "ese":
        return EffectiveSE(c)
    if attn == "ca":
        return ChannelAttention(c)
    if attn == "se":
        return SqueezeExcite(c, int(c_in * se_ratio))
    if attn == "none":
        return nn.Identity()
    raise ValueError(f"attn must be one of {ATTN_TYPES}, got {attn!r}")


class MBConv(nn.Module):
    """Inverted residual with linear bottleneck and channel attention.

    Parameters
    ----------
    c1, c2 : int
        Input and output channels.
    e : float
        Expansion ratio; hidden width ``int(c1 * e)``.
    attn : {"ese", "ca", "se", "none"}
        Channel attention on the expanded tensor.
    k : int
        Depthwise kernel size.
    dropout : float
        ``Dropout2d`` probability before the residual (identity in eval mode).
    shortcut : bool
        Add the input when ``c1 == c2``.

    Shapes: ``(B, c1, H, W) -> (B, c2, H, W)``.
    """

    def __init__(
        self,
        c1: int,
        c2: int,
        *,
        e: float = 4.0,
        attn: str = "ese",
        k: int = 3,
        dropout: float = 0.1,
        shortcut: bool = True,
    ) -> None:
        super().__init__()
        if attn not in ATTN_TYPES:
            raise ValueError(f"attn must be one of {ATTN_TYPES}, got {attn!r}")
        h = int(c1 * e)
        self.expand = Conv(c1, h, 1)
        self.dw = Conv(h, h, k, g=h)
        self.attn = make_attention(attn, h, c_in=c1)
        self.project = Conv(h, c2, 1, act=False)
        self.drop = nn.Dropout2d(dropout) if dropout > 0 else nn.Identity()
        self.add = shortcut and c1 == c2

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.drop(self.project(self.attn(self.dw(self.expand(x)))))
        return x + y if self.add else y


class CKMB(C3k2):
    """C3k2 with every Bottleneck replaced by :class:`MBConv` (the C3k shell is kept where ``c3k``).

    Parameters
    ----------
    c1, c2, n, c3k, e, g, shortcut
        As :class:`~sunkit.seg.blocks.C3k2`.
    expansion : float
        MBConv expansion ratio.
    attn : {"ese", "ca", "se", "none"}
        MBConv channel attention.
    dropout : float
        MBConv Dropout2d probability.
    """

    def __init__(
        self,
        c1: int,
        c2: int,
        n: int = 1,
        *,
        c3k: bool = False,
        e: float = 0.5,
        g: int = 1,
        shortcut: bool = True,
        expansion: float = 4.0,
        attn: str = "ese",
        dropout: float = 0.1,
    ) -> None:
        block_fn = partial(_mbconv, e=expansion, attn=attn, dropout=dropout, shortcut=shortcut)
        super().__init__(c1, c2, n, c3k=c3k, e=e, g=g, shortcut=shortcut, block_fn=block_fn)


def _mbconv(c1: int, c2: int, *, e: float, attn: str, dropout: float, shortcut: bool) -> MBConv:
    return MBConv(c1, c2, e=e, attn=attn, dropout=dropout, shortcut=shortcut)
