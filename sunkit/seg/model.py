"""YOLO11-seg backbone + neck + head, and the registry of the four MBLA-YOLO variants.

Interface (for the loss / trainer and predictor helpers)
--------------------------------------------------------
``model = build_model(variant="mbla-yolo", *, num_classes=2, scale=None)`` returns a :class:`SegModel`
with attributes ``num_classes``, ``reg_max`` (16), ``num_masks`` (32), ``stride`` (tensor ``[8., 16., 32.]``),
``variant``, ``scale``. Variants: ``yolo11n-seg``, ``yolo11n-seg-ckmb``, ``yolo11n-seg-ladh``, ``mbla-yolo``
(see :data:`VARIANTS`); ``scale`` in ``{"n", "s", "m"}`` (default ``"n"``).

``model(x)`` with ``x`` ``[B, 3, H, W]`` float RGB in ``[0, 1]``, ``H`` and ``W`` multiples of 32:

- ``model.train()``: returns ``(feats, mask_coeffs, proto)``

  - ``feats``: list of 3 tensors ``[B, 4*reg_max + nc, H/s, W/s]`` for s = 8, 16, 32 (64 box-DFL logits
    first, then ``nc`` class logits);
  - ``mask_coeffs``: ``[B, 32, A]``, ``A = sum(H/s * W/s)``, levels concatenated P3, P4, P5, row-major;
  - ``proto``: ``[B, 32, H/4, W/4]``.

- ``model.eval()``: returns ``(preds, proto)``

  - ``preds``: ``[B, 4 + nc + 32, A]``; rows 0-3 boxes ``xywh`` in input pixels (DFL expectation, then
    ``dist2bbox`` around anchor centres ``(col + 0.5, row + 0.5)`` times the stride), rows ``4:4+nc``
    sigmoid class scores, last 32 rows raw mask coefficients;
  - ``proto``: ``[B, 32, H/4, W/4]``.

- ``model(x, raw=True)`` forces the training outputs in eval mode (validation loss), ``raw=False`` the
  decoded ones.

Helpers for the loss: ``sunkit.seg.head.make_anchors(feats, strides, offset=0.5) -> (anchor_points [A, 2],
stride_tensor [A, 1])``, ``sunkit.seg.head.dist2bbox(distance, anchor_points, xywh=True, dim=-1)`` and
``sunkit.seg.head.bbox2dist(anchor_points, bbox_xyxy, reg_max)``. The DFL conv (``model.head.dfl``) is frozen.
``model.fuse()`` folds every BatchNorm into its conv (eval-mode outputs unchanged) and returns the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from sunkit.errors import ModelError
from sunkit.seg.blocks import C2PSA, SPPF, C3k2, Concat, Conv
from sunkit.seg.ckmb import ATTN_TYPES, CKMB
from sunkit.seg.head import LADHSegmentHead, SegmentHead

__all__ = [
    "Scale",
    "SCALES",
    "VariantSpec",
    "VARIANTS",
    "C3K2_LAYERS",
    "SegModel",
    "build_model",
    "list_variants",
]


@dataclass(frozen=True)
class Scale:
    """Compound-scaling constants of one model size.

    Attributes
    ----------
    depth : float
        Repeat multiplier (``max(round(n * depth), 1)`` for n > 1).
    width : float
        Channel multiplier (``ceil(min(c, max_channels) * width / 8) * 8``).
    max_channels : int
        Channel cap before scaling.
    force_c3k : bool
        Use C3k inside every C3k2 (scales m, l, x).
    """

    depth: float
    width: float
    max_channels: int
    force_c3k: bool = False

    def ch(self, c: int) -> int:
        """Scaled channel count of a YAML width ``c``."""
        return int(math.ceil(min(c, self.max_channels) * self.width / 8) * 8)

    def n(self, n: int) -> int:
        """Scaled repeat count of a YAML repeat ``n``."""
        return max(round(n * self.depth), 1) if n > 1 else n


#: Scale constants (depth, width, max_channels) of the reference YOLO11 family.
SCALES: dict[str, Scale] = {
    "n": Scale(0.50, 0.25, 1024),
    "s": Scale(0.50, 0.50, 1024),
    "m": Scale(0.50, 1.00, 512, force_c3k=True),
}

#: Indices of the eight C3k2 layers (backbone 2, 4, 6, 8; neck 13, 16, 19, 22).
C3K2_LAYERS = (2, 4, 6, 8, 13, 16, 19, 22)


@dataclass(frozen=True)
class VariantSpec:
    """One registered architecture.

    Attributes
    ----------
    name : str
        Registry name.
    head : {"segment", "ladh"}
        Head type.
    ckmb_layers : tuple of int
        C3k2 positions (from :data:`C3K2_LAYERS`) built as CKMB.
    ckmb_attn : str
        CKMB channel attention (``ese``, ``ca``, ``se``, ``none``).
    ckmb_expansion : float
        CKMB MBConv expansion ratio.
    description : str
        One line for listings.
    """

    name: str
    head: str = "segment"
    ckmb_layers: tuple[int, ...] = ()
    ckmb_attn: str = "ese"
    ckmb_expansion: float = 4.0
    description: str = ""

    def __post_init__(self) -> None:
        if self.head not in ("segment", "ladh"):
            raise ModelError(f"variant {self.name!r}: head must be 'segment' or 'ladh', got {self.head!r}")
        bad = [i for i in self.ckmb_layers if i not in C3K2_LAYERS]
        if bad:
            raise ModelError(f"variant {self.name!r}: ckmb_layers must be within {C3K2_LAYERS}, got {bad}")
        if self.ckmb_attn not in ATTN_TYPES:
            raise ModelError(
                f"variant {self.name!r}: ckmb_attn must be one of {ATTN_TYPES}, got {self.ckmb_attn!r}"
            )


#: The four variants of the paper's ablation.
VARIANTS: dict[str, VariantSpec] = {
    v.name: v
    for v in (
        VariantSpec("yolo11n-seg", description="YOLO11n-seg baseline"),
        VariantSpec("yolo11n-seg-ckmb", ckmb_layers=C3K2_LAYERS, description="baseline + CKMB at all 8 C3k2"),
        VariantSpec("yolo11n-seg-ladh", head="ladh", description="baseline + LADH head"),
        VariantSpec("mbla-yolo", head="ladh", ckmb_layers=C3K2_LAYERS, description="CKMB + LADH (MBLA-YOLO)"),
    )
}


def list_variants() -> list[str]:
    """Names of the registered variants."""
    return list(VARIANTS)


class SegModel(nn.Module):
    """YOLO11-style segmentation network (layers 0-22 plus a segmentation head as layer 23).

    Parameters
    ----------
    spec : VariantSpec
        Which blocks to use.
    num_classes : int
        Number of classes ``nc``.
    scale : str
        Key of :data:`SCALES`.
    in_channels : {3, 4}
        Input channels: 3 (RGB) or 4 (RGB + the depth channel of :mod:`sunkit.seg.depth_channel`).
    proto_skip : bool
        The prototypes also read the stride-4 features (see :func:`build_model`).

    Notes
    -----
    ``self.layers[i]`` is layer ``i`` of the YOLO11n-seg layer table (Upsample / Concat included); ``self.head`` is layer 23.
    See the module docstring for the forward interface.
    """

    def __init__(self, spec: VariantSpec, *, num_classes: int = 2, scale: str = "n", in_channels: int = 3,
                 proto_skip: bool = False) -> None:
        super().__init__()
        if in_channels not in (3, 4):
            raise ModelError(f"in_channels must be 3 (RGB) or 4 (RGB + depth), got {in_channels!r}")
        if scale not in SCALES:
            raise ModelError(f"scale must be one of {sorted(SCALES)}, got {scale!r}")
        if int(num_classes) != num_classes or num_classes < 1:
            raise ModelError(f"num_classes must be a positive integer, got {num_classes!r}")
        sc = SCALES[scale]
        self.variant = spec.name
        self.spec = spec
        self.scale = scale
        self.num_classes = int(num_classes)
        self.in_channels = int(in_channels)
        self.proto_skip = bool(proto_skip)
        self.reg_max = 16
        self.num_masks = 32
        ch = sc.ch

        def c3k2(idx: int, c1: int, c2: int, c3k: bool, e: float) -> nn.Module:
            n = sc.n(2)
            c3k = c3k or sc.force_c3k
            if idx in spec.ckmb_layers:
                return CKMB(c1, c2, n, c3k=c3k, e=e, expansion=spec.ckmb_expansion, attn=spec.ckmb_attn)
            return C3k2(c1, c2, n, c3k=c3k, e=e)

        c0, c1_, c2_, c3_, c4_ = ch(64), ch(128), ch(256), ch(512), ch(1024)
        p3, p4, p5 = ch(256), ch(512), ch(1024)
        layers: list[nn.Module] = [
            Conv(self.in_channels, c0, 3, 2),  # 0  P1/2
            Conv(c0, c1_, 3, 2),  # 1  P2/4
            c3k2(2, c1_, c2_, False, 0.25),  # 2
            Conv(c2_, c2_, 3, 2),  # 3  P3/8
            c3k2(4, c2_, c3_, False, 0.25),  # 4
            Conv(c3_, c3_, 3, 2),  # 5  P4/16
            c3k2(6, c3_, c3_, True, 0.5),  # 6
            Conv(c3_, c4_, 3, 2),  # 7  P5/32
            c3k2(8, c4_, c4_, True, 0.5),  # 8
            SPPF(c4_, c4_, 5),  # 9
            C2PSA(c4_, c4_, sc.n(2), e=0.5),  # 10
            nn.Upsample(scale_factor=2.0, mode="nearest"),  # 11
            Concat(1),  # 12 [11, 6]
            c3k2(13, c4_ + c3_, p4, False, 0.5),  # 13
            nn.Upsample(scale_factor=2.0, mode="nearest"),  # 14
            Concat(1),  # 15 [14, 4]
            c3k2(16, p4 + c3_, p3, False, 0.5),  # 16 P3 out
            Conv(p3, p3, 3, 2),  # 17
            Concat(1),  # 18 [17, 13]
            c3k2(19, p3 + p4, p4, False, 0.5),  # 19 P4 out
            Conv(p4, p4, 3, 2),  # 20
            Concat(1),  # 21 [20, 10]
            c3k2(22, p4 + c4_, p5, True, 0.5),  # 22 P5 out
        ]
        self.layers = nn.ModuleList(layers)
        head_cls = LADHSegmentHead if spec.head == "ladh" else SegmentHead
        self.head = head_cls(
            self.num_classes, nm=self.num_masks, npr=ch(256), ch=(p3, p4, p5), reg_max=self.reg_max,
            proto_fine=c2_ if self.proto_skip else 0,
        )
        self.fused = False

    @property
    def stride(self) -> torch.Tensor:
        """Strides of P3, P4, P5 in input pixels: tensor ``[8., 16., 32.]``."""
        return self.head.stride

    def forward_features(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Backbone + neck: ``[B, in_channels, H, W] -> [P3 [B, c, H/8, W/8], P4 [.., H/16, ..], P5 [.., H/32, ..]]``,
        then, with ``proto_skip``, the stride-4 features ``[B, c, H/4, W/4]`` (layer 2) the prototypes read."""
        m = self.layers
        x = m[1](m[0](x))
        x2 = m[2](x)  # stride 4
        x = m[3](x2)
        x4 = m[4](x)  # stride 8
        x6 = m[6](m[5](x4))  # stride 16
        x10 = m[10](m[9](m[8](m[7](x6))))  # stride 32
        x13 = m[13](m[12]([m[11](x10), x6]))
        x16 = m[16](m[15]([m[14](x13), x4]))  # P3
        x19 = m[19](m[18]([m[17](x16), x13]))  # P4
        x22 = m[22](m[21]([m[20](x19), x10]))  # P5
        return [x16, x19, x22, x2] if self.proto_skip else [x16, x19, x22]

    def forward(self, x: torch.Tensor, *, raw: bool | None = None):
        """Run the network; see the module docstring for the outputs in train / eval mode.

        Parameters
        ----------
        x : Tensor
            ``[B, 3, H, W]`` float RGB in ``[0, 1]``; ``H`` and ``W`` multiples of 32.
        raw : bool, optional
            Force training outputs (True) or decoded outputs (False); default follows ``self.training``.
        """
        return self.head(self.forward_features(x), raw=raw)

    def fuse(self) -> SegModel:
        """Fold every BatchNorm into its convolution, in place; returns ``self``.

        Outputs in eval mode are unchanged up to float rounding. A fused model should not be trained.
        """
        for mod in self.modules():
            if isinstance(mod, Conv):
                mod.fuse()
        self.fused = True
        return self


def build_model(variant: str = "mbla-yolo", *, num_classes: int = 2, scale: str | None = None,
                in_channels: int = 3, proto_skip: bool = False) -> SegModel:
    """Build a registered segmentation model with freshly initialised weights.

    Parameters
    ----------
    variant : str
        One of :data:`VARIANTS` (``yolo11n-seg``, ``yolo11n-seg-ckmb``, ``yolo11n-seg-ladh``, ``mbla-yolo``).
    num_classes : int
        Number of classes (2: disc_surface, disc_edge).
    scale : {"n", "s", "m"}, optional
        Model size; default ``"n"``.
    in_channels : {3, 4}
        3: RGB input ``[B, 3, H, W]``; 4: RGB + depth channel ``[B, 4, H, W]``.
    proto_skip : bool
        The prototypes also read the backbone's stride-4 features (:class:`sunkit.seg.blocks.Proto`,
        ``fine``): finer band outlines for the edge model. Off: the paper's architecture.

    Returns
    -------
    SegModel
        In training mode.

    Raises
    ------
    ModelError
        Unknown variant or scale, or a bad class count.
    """
    if variant not in VARIANTS:
        raise ModelError(f"unknown variant {variant!r}; expected one of {list(VARIANTS)}")
    return SegModel(VARIANTS[variant], num_classes=num_classes, scale=scale or "n", in_channels=in_channels,
                    proto_skip=proto_skip)
