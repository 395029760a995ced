"""A depth channel for a four-channel segmentation model (RGB + depth).

A model with ``in_channels == 4`` reads the capture's depth as an 8-bit fourth channel beside the
RGB image. Depth is encoded *relative to the head*, so that the same band looks the same at 400 mm
and at 1,200 mm:

    level = clip(round(128 + (depth_mm - reference_mm) / DEPTH_MM_PER_LEVEL), 1, 255)

with ``reference_mm`` the median of the valid depth in the central third of the image (a zoom crop
and a training crop are both centred on the head) and level 0 where the sensor gave no depth
(0 mm) or outside the image (letterbox padding). At 2 mm a level the channel spans 254 mm either
side of the reference: the whole head, nearer surfaces and the background saturating at 255.

Only numpy (no torch, no OpenCV), so data-loader workers and the predictor share one definition.
"""

from __future__ import annotations

import numpy as np

from sunkit.errors import ValidationError

__all__ = ["DEPTH_MM_PER_LEVEL", "DEPTH_PAD_LEVEL", "depth_reference_mm", "encode_depth", "pad_values", "with_depth"]

#: Millimetres of depth per level of the 8-bit depth channel.
DEPTH_MM_PER_LEVEL = 2.0
#: The depth channel's value where there is no depth (no measurement, padding).
DEPTH_PAD_LEVEL = 0


def depth_reference_mm(depth_mm: np.ndarray) -> float | None:
    """Median valid depth (mm) of the central third of ``depth_mm`` ((H, W) mm, 0 = none); None
    when that window holds no valid depth (then the whole image's median, or None if it has none)."""
    d = np.asarray(depth_mm, dtype=np.float64)
    if d.ndim != 2:
        raise ValidationError(f"depth_mm: expected (H, W), got shape {d.shape}")
    h, w = d.shape
    centre = d[h // 3: h - h // 3, w // 3: w - w // 3]
    for region in (centre, d):
        v = region[np.isfinite(region) & (region > 0)]
        if v.size:
            return float(np.median(v))
    return None


def encode_depth(depth_mm: np.ndarray) -> np.ndarray:
    """The depth channel of an image: (H, W) uint8 levels from ``depth_mm`` ((H, W) mm, 0 or
    non-finite = no measurement), relative to :func:`depth_reference_mm` (see the module docstring).
    An image without any valid depth is all :data:`DEPTH_PAD_LEVEL`."""
    d = np.asarray(depth_mm, dtype=np.float64)
    ref = depth_reference_mm(d)
    out = np.full(d.shape, DEPTH_PAD_LEVEL, dtype=np.uint8)
    if ref is None:
        return out
    valid = np.isfinite(d) & (d > 0)
    out[valid] = np.clip(np.rint(128.0 + (d[valid] - ref) / DEPTH_MM_PER_LEVEL), 1, 255).astype(np.uint8)
    return out


def with_depth(color: np.ndarray, depth_mm: np.ndarray) -> np.ndarray:
    """``color`` ((H, W, 3) uint8 RGB) with the depth channel of ``depth_mm`` ((H, W) mm, aligned
    pixel for pixel) appended: (H, W, 4) uint8."""
    color = np.asarray(color)
    depth_mm = np.asarray(depth_mm)
    if color.ndim != 3 or color.shape[2] != 3 or color.dtype != np.uint8:
        raise ValidationError(f"color: expected (H, W, 3) uint8 RGB, got {color.shape} {color.dtype}")
    if depth_mm.shape != color.shape[:2]:
        raise ValidationError(f"depth: {depth_mm.shape} does not match the colour image's {color.shape[:2]}")
    return np.concatenate([color, encode_depth(depth_mm)[..., None]], axis=2)


def pad_values(img: np.ndarray, grey: int = 114) -> tuple[int, ...]:
    """Padding of ``img``'s channels: ``grey`` for RGB ((H, W, 3)), and for an RGB + depth image
    ((H, W, 4)) :data:`DEPTH_PAD_LEVEL` ("no depth") in the fourth."""
    if img.ndim == 3 and img.shape[2] == 4:
        return (int(grey),) * 3 + (DEPTH_PAD_LEVEL,)
    return (int(grey),) * 3
