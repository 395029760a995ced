"""Building blocks of the YOLO11-seg family, written from their published description.

Every block takes ``(B, C, H, W)`` float tensors and returns ``(B, C', H', W')`` float tensors. Channel
counts are plain integers (already scaled by the model's width multiplier); no block reads a config.

Blocks
------
:class:`Conv` (conv-BN-SiLU, foldable), :class:`DWConv`, :class:`Bottleneck`, :class:`C3k`,
:class:`C3k2`, :class:`SPPF`, :class:`Attention`, :class:`PSABlock`, :class:`C2PSA`, :class:`Proto`,
:class:`DFL`, :class:`Concat`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import nn

__all__ = [
    "BN_EPS",
    "BN_MOMENTUM",
    "Conv",
    "DWConv",
    "Bottleneck",
    "C3k",
    "C3k2",
    "SPPF",
    "Attention",
    "PSABlock",
    "C2PSA",
    "Proto",
    "DFL",
    "Concat",
    "fuse_conv_bn",
]

#: BatchNorm settings of the reference (PyTorch convention: running <- 0.97 running + 0.03 batch).
BN_EPS = 1e-3
BN_MOMENTUM = 0.03

#: A factory ``block_fn(c_in, c_out) -> nn.Module`` used to swap the inner block of C3k / C3k2.
BlockFn = Callable[[int, int], nn.Module]


def fuse_conv_bn(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> nn.Conv2d:
    """Fold an eval-mode BatchNorm into the preceding convolution.

    Parameters
    ----------
    conv : nn.Conv2d
        Convolution (with or without bias).
    bn : nn.BatchNorm2d
        BatchNorm applied to ``conv``'s output, with running statistics.

    Returns
    -------
    nn.Conv2d
        A new convolution with a bias, so that ``fused(x) == bn.eval()(conv(x))`` up to rounding.
    """
    fused = nn.Conv2d(
        conv.in_channels,
        conv.out_channels,
        conv.kernel_size,
        stride=conv.stride,
        padding=conv.padding,
        dilation=conv.dilation,
        groups=conv.groups,
        bias=True,
    ).to(device=conv.weight.device, dtype=conv.weight.dtype)
    with torch.no_grad():
        std = torch.sqrt(bn.running_var + bn.eps)
        gamma = bn.weight if bn.weight is not None else torch.ones_like(std)
        beta = bn.bias if bn.bias is not None else torch.zeros_like(std)
        scale = gamma / std  # [C_out]
        fused.weight.copy_(conv.weight * scale.view(-1, 1, 1, 1))
        b0 = conv.bias if conv.bias is not None else torch.zeros_like(std)
        fused.bias.copy_(beta + (b0 - bn.running_mean) * scale)
    fused.weight.requires_grad_(conv.weight.requires_grad)
    return fused


class Conv(nn.Module):
    """``act(BN(conv(x)))`` with a bias-free conv and padding ``k // 2``.

    Parameters
    ----------
    c1, c2 : int
        Input and output channels.
    k : int
        Square kernel size.
    s : int
        Stride.
    g : int
        Groups.
    act : bool
        Apply SiLU (in-place) when True; identity otherwise.

    Shapes: ``(B, c1, H, W) -> (B, c2, ceil(H / s), ceil(W / s))``.
    """

    def __init__(self, c1: int, c2: int, k: int = 1, s: int = 1, *, g: int = 1, act: bool = True) -> None:
        super().__init__()
        self.conv = nn.Conv2d(c1, c2, k, s, padding=k // 2, groups=g, bias=False)
        self.bn: nn.BatchNorm2d | None = nn.BatchNorm2d(c2, eps=BN_EPS, momentum=BN_MOMENTUM)
        self.act = nn.SiLU(inplace=True) if act else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.conv(x)
        if self.bn is not None:
            x = self.bn(x)
        return self.act(x)

    @torch.no_grad()
    def fuse(self) -> None:
        """Fold the BatchNorm into the conv (in place); a no-op when already fused."""
        if self.bn is None:
            return
        self.conv = fuse_conv_bn(self.conv, self.bn)
        self.bn = None


class DWConv(Conv):
    """Depthwise :class:`Conv`: ``groups = gcd(c1, c2)``."""

    def __init__(self, c1: int, c2: int, k: int = 1, s: int = 1, *, act: bool = True) -> None:
        super().__init__(c1, c2, k, s, g=math.gcd(c1, c2), act=act)


class Bottleneck(nn.Module):
    """Two convs with an optional residual: ``x + cv2(cv1(x))`` (residual only if ``c1 == c2``).

    Parameters
    ----------
    c1, c2 : int
        Input and output channels.
    shortcut : bool
        Add the input when the shapes allow it.
    g : int
        Groups of the second conv.
    k : tuple of int
        Kernel sizes of the two convs.
    e : float
        Hidden width ratio, ``h = int(c2 * e)``.
    """

    def __init__(
        self,
        c1: int,
        c2: int,
        *,
        shortcut: bool = True,
        g: int = 1,
        k: tuple[int, int] = (3, 3),
        e: float = 0.5,
    ) -> None:
        super().__init__()
        h = int(c2 * e)
        self.cv1 = Conv(c1, h, k[0], 1)
        self.cv2 = Conv(h, c2, k[1], 1, g=g)
        self.add = shortcut and c1 == c2

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.cv2(self.cv1(x))
        return x + y if self.add else y


class C3k(nn.Module):
    """CSP block with three 1x1 convs: ``cv3(cat[m(cv1(x)), cv2(x)])``.

    Parameters
    ----------
    c1, c2 : int
        Input and output channels.
    n : int
        Number of inner blocks in sequence.
    shortcut : bool
        Residual in the inner Bottlenecks.
    g : int
        Groups of the inner Bottlenecks.
    e : float
        Hidden width ratio, ``h = int(c2 * e)``.
    k : int
        Kernel size of the inner Bottlenecks (both convs).
    block_fn : callable, optional
        ``block_fn(h, h) -> nn.Module`` replacing the inner Bottleneck (CKMB uses MBConv here).
    """

    def __init__(
        self,
        c1: int,
        c2: int,
        n: int = 2,
        *,
        shortcut: bool = True,
        g: int = 1,
        e: float = 0.5,
        k: int = 3,
        block_fn: BlockFn | None = None,
    ) -> None:
        super().__init__()
        h = int(c2 * e)
        self.cv1 = Conv(c1, h, 1, 1)
        self.cv2 = Conv(c1, h, 1, 1)
        self.cv3 = Conv(2 * h, c2, 1)
        if block_fn is None:
            blocks = [Bottleneck(h, h, shortcut=shortcut, g=g, k=(k, k), e=1.0) for _ in range(n)]
        else:
            blocks = [block_fn(h, h) for _ in range(n)]
        self.m = nn.Sequential(*blocks)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.cv3(torch.cat((self.m(self.cv1(x)), self.cv2(x)), 1))


class C3k2(nn.Module):
    """C2f-style CSP block: split ``cv1(x)`` in two, chain ``n`` blocks on the second half, concat all.

    Parameters
    ----------
    c1, c2 : int
        Input and output channels.
    n : int
        Number of inner blocks.
    c3k : bool
        Inner block is :class:`C3k` (``n=2``) when True, a 3x3/3x3 :class:`Bottleneck` (e=0.5) otherwise.
    e : float
        Hidden width ratio, ``c = int(c2 * e)``.
    g : int
        Groups of the inner blocks.
    shortcut : bool
        Residual in the inner blocks (on everywhere in YOLO11).
    block_fn : callable, optional
        ``block_fn(c, c) -> nn.Module`` replacing every Bottleneck (including those inside C3k).

    Shapes: ``(B, c1, H, W) -> (B, c2, H, W)``.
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
        block_fn: BlockFn | None = None,
    ) -> None:
        super().__init__()
        self.c = int(c2 * e)
        c = self.c
        self.cv1 = Conv(c1, 2 * c, 1, 1)
        self.cv2 = Conv((2 + n) * c, c2, 1)
        blocks: list[nn.Module] = []
        for _ in range(n):
            if c3k:
                blocks.append(C3k(c, c, 2, shortcut=shortcut, g=g, block_fn=block_fn))
            elif block_fn is not None:
                blocks.append(block_fn(c, c))
            else:
                blocks.append(Bottleneck(c, c, shortcut=shortcut, g=g, k=(3, 3), e=0.5))
        self.m = nn.ModuleList(blocks)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = list(self.cv1(x).chunk(2, 1))  # 2 x [B, c, H, W]
        for m in self.m:
            y.append(m(y[-1]))
        return self.cv2(torch.cat(y, 1))  # [B, (2+n)c, H, W] -> [B, c2, H, W]


class SPPF(nn.Module):
    """Spatial pyramid pooling (fast): three chained 5x5 max-pools, concat, 1x1 conv.

    ``cv1`` keeps its SiLU (YOLO11 rows). Shapes: ``(B, c1, H, W) -> (B, c2, H, W)``.
    """

    def __init__(self, c1: int, c2: int, k: int = 5) -> None:
        super().__init__()
        h = c1 // 2
        self.cv1 = Conv(c1, h, 1, 1)
        self.cv2 = Conv(4 * h, c2, 1, 1)
        self.m = nn.MaxPool2d(kernel_size=k, stride=1, padding=k // 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = [self.cv1(x)]
        for _ in range(3):
            y.append(self.m(y[-1]))
        return self.cv2(torch.cat(y, 1))


class Attention(nn.Module):
    """Multi-head self-attention over the ``H*W`` positions with a depthwise positional conv.

    Parameters
    ----------
    dim : int
        Channels ``C``.
    num_heads : int
        Heads; ``head_dim = C // num_heads``.
    attn_ratio : float
        ``key_dim = int(head_dim * attn_ratio)``.

    Shapes: ``(B, C, H, W) -> (B, C, H, W)``.
    """

    def __init__(self, dim: int, num_heads: int = 8, attn_ratio: float = 0.5) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.head_dim = dim // num_heads
        self.key_dim = int(self.head_dim * attn_ratio)
        self.scale = self.key_dim**-0.5
        nh_kd = self.key_dim * num_heads
        self.qkv = Conv(dim, dim + 2 * nh_kd, 1, act=False)
        self.proj = Conv(dim, dim, 1, act=False)
        self.pe = Conv(dim, dim, 3, 1, g=dim, act=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, h, w = x.shape
        n = h * w
        qkv = self.qkv(x).view(b, self.num_heads, 2 * self.key_dim + self.head_dim, n)
        q, k, v = qkv.split([self.key_dim, self.key_dim, self.head_dim], dim=2)  # [B, h, d, N]
        # softmax over keys of (q * scale)^T k, then v attn^T; written with SDPA (same maths, faster).
        out = F.scaled_dot_product_attention(
            q.transpose(-2, -1), k.transpose(-2, -1), v.transpose(-2, -1), scale=self.scale
        )  # [B, heads, N, head_dim]
        out = out.transpose(-2, -1).reshape(b, c, h, w)
        out = out + self.pe(v.reshape(b, c, h, w))
        return self.proj(out)


class PSABlock(nn.Module):
    """``x + attn(x)`` then ``x + ffn(x)``; the FFN is 1x1 C->2C (SiLU) then 1x1 2C->C (linear)."""

    def __init__(self, c: int, *, attn_ratio: float = 0.5, num_heads: int = 4, shortcut: bool = True) -> None:
        super().__init__()
        self.attn = Attention(c, num_heads=num_heads, attn_ratio=attn_ratio)
        self.ffn = nn.Sequential(Conv(c, 2 * c, 1), Conv(2 * c, c, 1, act=False))
        self.add = shortcut

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(x) if self.add else self.attn(x)
        return x + self.ffn(x) if self.add else self.ffn(x)


class C2PSA(nn.Module):
    """CSP wrapper around ``n`` :class:`PSABlock` s; requires ``c1 == c2``.

    Shapes: ``(B, c1, H, W) -> (B, c2, H, W)``.
    """

    def __init__(self, c1: int, c2: int, n: int = 1, *, e: float = 0.5) -> None:
        super().__init__()
        if c1 != c2:
            raise ValueError(f"C2PSA needs c1 == c2, got c1={c1}, c2={c2}")
        self.c = int(c1 * e)
        self.cv1 = Conv(c1, 2 * self.c, 1, 1)
        self.cv2 = Conv(2 * self.c, c1, 1)
        self.m = nn.Sequential(
            *(PSABlock(self.c, attn_ratio=0.5, num_heads=max(self.c // 64, 1)) for _ in range(n))
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a, b = self.cv1(x).split((self.c, self.c), dim=1)
        b = self.m(b)
        return self.cv2(torch.cat((a, b), 1))


class Proto(nn.Module):
    """Mask prototypes: 3x3 conv, 2x transposed conv (bias, no BN/act), 3x3 conv, 1x1 conv (SiLU).

    Shapes: ``(B, c1, H, W) -> (B, c2, 2H, 2W)``.

    With ``fine > 0`` (the edge model's option, :class:`sunkit.seg.model.SegModel` ``proto_skip``)
    the prototypes also see a finer feature map ``(B, fine, 2H, 2W)`` (the backbone's stride-4
    level): the upsampled features and it, concatenated, pass a 3x3 conv and a 1x1 conv whose output
    is added to the prototypes. That 1x1 conv starts at zero, so a model started from one without
    the skip gives that model's outputs until training moves it.
    """

    def __init__(self, c1: int, c_: int = 256, c2: int = 32, *, fine: int = 0) -> None:
        super().__init__()
        self.cv1 = Conv(c1, c_, 3)
        self.upsample = nn.ConvTranspose2d(c_, c_, 2, 2, 0, bias=True)
        self.cv2 = Conv(c_, c_, 3)
        self.cv3 = Conv(c_, c2, 1)
        self.fine = int(fine)
        if self.fine:
            self.fine1 = Conv(c_ + self.fine, c_, 3)
            self.fine2 = nn.Conv2d(c_, c2, 1)
            nn.init.zeros_(self.fine2.weight)
            nn.init.zeros_(self.fine2.bias)

    def forward(self, x: torch.Tensor, fine: torch.Tensor | None = None) -> torch.Tensor:
        y = self.cv2(self.upsample(self.cv1(x)))
        out = self.cv3(y)
        if self.fine:
            if fine is None:
                raise ValueError("Proto: this prototype branch takes the stride-4 features too (fine=...)")
            out = out + self.fine2(self.fine1(torch.cat([y, fine], 1)))
        return out


class DFL(nn.Module):
    """Distribution focal loss integral: expectation over ``reg_max`` bins (frozen 1x1 conv, weights 0..15).

    Shapes: ``(B, 4 * reg_max, A) -> (B, 4, A)`` distances in grid units.
    """

    def __init__(self, reg_max: int = 16) -> None:
        super().__init__()
        self.reg_max = reg_max
        self.conv = nn.Conv2d(reg_max, 1, 1, bias=False).requires_grad_(False)
        with torch.no_grad():
            self.conv.weight.copy_(torch.arange(reg_max, dtype=torch.float).view(1, reg_max, 1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, _, a = x.shape
        p = x.view(b, 4, self.reg_max, a).transpose(2, 1).softmax(1)  # [B, reg_max, 4, A]
        return self.conv(p).view(b, 4, a)


class Concat(nn.Module):
    """Concatenate a list of tensors along ``dim`` (channels by default)."""

    def __init__(self, dim: int = 1) -> None:
        super().__init__()
        self.dim = dim

    def forward(self, xs: list[torch.Tensor]) -> torch.Tensor:
        return torch.cat(xs, self.dim)
