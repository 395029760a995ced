"""Parameter and GFLOP counts of the segmentation variants, in two conventions.

Conventions
-----------
``reference`` (what the paper reports)
    The Ultralytics 8.3 / thop 2.0 convention: a forward on a 32x32 proxy image, multiplied by
    ``(imgsz / 32)^2``. Leaf modules are counted by **exact type**: ``Conv2d`` / ``ConvTranspose2d``
    ``out.numel * (C_in / groups) * kh * kw`` MACs (no bias term), ``BatchNorm2d`` ``4 * in.numel`` (affine), nearest
    ``Upsample`` ``out.numel``, ``AdaptiveAvgPool2d`` ``(k + 1) * out.numel`` (k = pooled window size),
    ``Linear`` ``in_features * out.numel``; everything else (activations, pooling, matmuls, cat, add) is free.
    ``GFLOPs = 2 * MACs / 1e9``. Anything acting on a globally pooled map (the eSE of CKMB) is also scaled
    by ``(imgsz / 32)^2``, which is why CKMB looks heavier in this convention.
``true``
    The same per-module rules on a true ``imgsz x imgsz`` input, without extrapolation.

The two agree for the baseline and LADH variants; they differ for CKMB models.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from sunkit.errors import ValidationError

__all__ = [
    "CONVENTIONS",
    "count_params",
    "count_macs",
    "gflops",
    "model_info",
    "model_info_true",
    "format_model_info",
]

#: Names of the two GFLOP conventions.
CONVENTIONS = ("reference", "true")

_PROXY_PX = 32


def _conv_macs(m: nn.Module, inp: tuple[torch.Tensor, ...], out: torch.Tensor) -> int:
    kh, kw = m.kernel_size
    return out.numel() * (m.in_channels // m.groups) * kh * kw


def _bn_macs(m: nn.Module, inp: tuple[torch.Tensor, ...], out: torch.Tensor) -> int:
    # thop 2.0: 2 * numel (normalise) plus 2 * numel when affine
    return (4 if m.affine else 2) * inp[0].numel()


def _upsample_macs(m: nn.Module, inp: tuple[torch.Tensor, ...], out: torch.Tensor) -> int:
    return out.numel() if m.mode == "nearest" else 0


def _adaptive_avg_macs(m: nn.Module, inp: tuple[torch.Tensor, ...], out: torch.Tensor) -> int:
    in_hw = torch.tensor(inp[0].shape[2:])
    out_hw = torch.tensor(out.shape[2:])
    k = int(torch.prod(torch.div(in_hw, out_hw, rounding_mode="floor")).item())
    return (k + 1) * out.numel()


def _linear_macs(m: nn.Module, inp: tuple[torch.Tensor, ...], out: torch.Tensor) -> int:
    return m.in_features * out.numel()


_RULES: dict[type, Callable[[nn.Module, tuple[torch.Tensor, ...], torch.Tensor], int]] = {
    nn.Conv2d: _conv_macs,
    nn.ConvTranspose2d: _conv_macs,
    nn.BatchNorm2d: _bn_macs,
    nn.Upsample: _upsample_macs,
    nn.AdaptiveAvgPool2d: _adaptive_avg_macs,
    nn.Linear: _linear_macs,
}


def count_params(model: nn.Module) -> int:
    """Number of parameters (trainable and frozen; BN weight and bias included, running stats excluded)."""
    return sum(p.numel() for p in model.parameters())


@torch.no_grad()
def count_macs(model: nn.Module, height_px: int, width_px: int) -> int:
    """Multiply-accumulates of one eval-mode forward on a ``[1, C, height_px, width_px]`` zero image
    (``C`` the model's ``in_channels``: 3, or 4 for an RGB + depth model).

    Counted by forward hooks on leaf modules matched by exact type (see the module docstring).
    The model's train/eval state is restored afterwards.
    """
    total = [0]
    handles = []

    def hook(m: nn.Module, inp: tuple[torch.Tensor, ...], out: torch.Tensor) -> None:
        total[0] += int(_RULES[type(m)](m, inp, out))

    for mod in model.modules():
        if type(mod) in _RULES:
            handles.append(mod.register_forward_hook(hook))
    was_training = model.training
    p = next(model.parameters())
    try:
        model.eval()
        c = int(getattr(model, "in_channels", 3))
        model(torch.zeros(1, c, height_px, width_px, dtype=p.dtype, device=p.device))
    finally:
        for h in handles:
            h.remove()
        model.train(was_training)
    return total[0]


def gflops(model: nn.Module, *, imgsz: int = 640, convention: str = "reference") -> float:
    """GFLOPs (``2 * MACs / 1e9``) of one ``imgsz x imgsz`` forward.

    Parameters
    ----------
    model : nn.Module
        A :class:`~sunkit.seg.model.SegModel` (fused or not).
    imgsz : int
        Square input size in pixels; a multiple of 32 for ``convention="true"``.
    convention : {"reference", "true"}
        ``reference``: 32x32 proxy times ``(imgsz / 32)^2`` (Ultralytics 8.3, the paper's numbers);
        ``true``: true full-resolution count.

    Raises
    ------
    ValidationError
        Unknown convention or unusable ``imgsz``.
    """
    if convention not in CONVENTIONS:
        raise ValidationError(f"convention must be one of {CONVENTIONS}, got {convention!r}")
    if imgsz <= 0 or (convention == "true" and imgsz % 32):
        raise ValidationError(f"imgsz must be a positive multiple of 32, got {imgsz}")
    if convention == "reference":
        return 2.0 * count_macs(model, _PROXY_PX, _PROXY_PX) / 1e9 * (imgsz / _PROXY_PX) ** 2
    return 2.0 * count_macs(model, imgsz, imgsz) / 1e9


def _info(variant: str, num_classes: int, imgsz: int, convention: str) -> dict:
    from sunkit.seg.model import build_model

    model = build_model(variant, num_classes=num_classes).eval()
    params = count_params(model)
    g = gflops(model, imgsz=imgsz, convention=convention)
    model.fuse()
    return {
        "variant": variant,
        "params": params,
        "params_fused": count_params(model),
        "gflops": round(g, 4),
        "gflops_fused": round(gflops(model, imgsz=imgsz, convention=convention), 4),
    }


def model_info(variant: str, *, num_classes: int = 2, imgsz: int = 640) -> dict:
    """Parameters and GFLOPs of a variant in the reference (paper) convention.

    Parameters
    ----------
    variant : str
        A registered variant name.
    num_classes : int
        Number of classes.
    imgsz : int
        Square input size in pixels.

    Returns
    -------
    dict
        Exactly the keys ``variant`` (str), ``params`` and ``params_fused`` (int), ``gflops`` and
        ``gflops_fused`` (float, 32x32 proxy x ``(imgsz/32)^2``, rounded to 4 decimals).

    Examples
    --------
    >>> model_info("yolo11n-seg", num_classes=1)["params_fused"]
    2834763
    """
    return _info(variant, num_classes, imgsz, "reference")


def model_info_true(variant: str, *, num_classes: int = 2, imgsz: int = 640) -> dict:
    """Like :func:`model_info` but with GFLOPs counted on a true ``imgsz x imgsz`` input (same keys)."""
    return _info(variant, num_classes, imgsz, "true")


def format_model_info(info: dict, other: dict | None = None, *, imgsz: int | None = None) -> str:
    """Human-readable summary of :func:`model_info` (and optionally :func:`model_info_true`).

    Parameters
    ----------
    info : dict
        Output of :func:`model_info` (reference convention).
    other : dict, optional
        Output of :func:`model_info_true` for the same variant and class count.
    imgsz : int, optional
        Input size to name in the text.

    Returns
    -------
    str
        A few lines, no trailing newline.
    """
    size = f" @ {imgsz}x{imgsz}" if imgsz else ""
    lines = [
        f"{info['variant']}: {info['params']:,} parameters ({info['params_fused']:,} fused)",
        f"  GFLOPs{size}, reference convention (Ultralytics 8.3, 32x32 proxy, as the paper reports): "
        f"{info['gflops']:.3f} ({info['gflops_fused']:.3f} fused)",
    ]
    if other is not None:
        lines.append(
            f"  GFLOPs{size}, full-resolution count: {other['gflops']:.3f} ({other['gflops_fused']:.3f} fused)"
        )
    return "\n".join(lines)
