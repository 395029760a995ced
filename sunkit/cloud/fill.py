"""Fill and upsample a region over its fitted surface ("interpolation and upsampling").

Occluded or missing depth inside a segmented region (holes from grazing angles, speckle, blobs) is
completed by intersecting the viewing rays of the region's pixels with the surface fitted to its
valid interior, optionally on a sub-pixel grid. Only rays of pixels inside the mask are used, so the
completion never goes beyond the region's boundary.
"""

from __future__ import annotations

import numpy as np

from sunkit.cloud.project import pixel_rays, valid_depth
from sunkit.errors import ValidationError

__all__ = ["fill"]


def fill(
    mask: np.ndarray,
    intrinsics,
    surface,
    *,
    depth_mm: np.ndarray | None = None,
    inliers: np.ndarray | None = None,
    upsample: int = 1,
    stride: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Complete a region's point cloud over a fitted surface.

    Parameters
    ----------
    mask : (H, W) bool
        The region; only its pixels produce points.
    intrinsics : sunkit.io.Intrinsics
    surface : HeightSurface or Cylinder
        Anything with ``intersect_rays(rays) -> (points, hit)`` (:class:`sunkit.cloud.HeightSurface`,
        :class:`sunkit.cloud.Cylinder`).
    depth_mm : (H, W) float or None, keyword-only
        When given, pixels in ``inliers`` (default: all valid pixels) keep their measured point and
        only the rest are synthesised; when None, every point comes from the surface.
    inliers : (H, W) bool or None, keyword-only
        Pixels whose measured depth is trusted.
    upsample : int, keyword-only
        Synthesised rays per pixel side (``upsample**2`` per pixel, on a regular sub-pixel grid);
        measured pixels stay one point each.
    stride : int, keyword-only
        Use every ``stride``-th pixel in each direction (a coarser, faster cloud).

    Returns
    -------
    points : (M, 3) float64
        Millimetres, camera frame.
    measured : (M,) bool
        True for points taken from the depth image, False for synthesised ones.
    """
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise ValidationError(f"fill: mask must be (H, W), got shape {m.shape}")
    if upsample < 1 or stride < 1:
        raise ValidationError(f"fill: upsample and stride must be >= 1, got {upsample}, {stride}")
    if stride > 1:
        sel = np.zeros_like(m)
        sel[::stride, ::stride] = True
        m = m & sel
    if depth_mm is not None:
        d = np.asarray(depth_mm, dtype=np.float64)
        keep = valid_depth(d) & m if inliers is None else (np.asarray(inliers, dtype=bool) & m & valid_depth(d))
    else:
        d = None
        keep = np.zeros_like(m)
    rows, cols = np.nonzero(keep)
    parts, flags = [], []
    if len(rows):
        z = d[rows, cols]
        meas = pixel_rays(np.column_stack([cols, rows]), intrinsics) * z[:, None]
        parts.append(meas)
        flags.append(np.ones(len(meas), dtype=bool))
    rows, cols = np.nonzero(m & ~keep)
    if len(rows):
        offs = (np.arange(upsample) + 0.5) / upsample - 0.5
        du, dv = np.meshgrid(offs, offs)
        uu = (cols[:, None] + du.ravel()[None, :]).ravel()
        vv = (rows[:, None] + dv.ravel()[None, :]).ravel()
        pts, hit = surface.intersect_rays(pixel_rays(np.column_stack([uu, vv]), intrinsics))
        parts.append(pts[hit])
        flags.append(np.zeros(int(hit.sum()), dtype=bool))
    if not parts:
        return np.zeros((0, 3)), np.zeros(0, dtype=bool)
    return np.concatenate(parts), np.concatenate(flags)
