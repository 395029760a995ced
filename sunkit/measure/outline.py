"""Region outlines in the image: sub-pixel boundaries and the share of an outline hidden by occluders.

A region's outline comes from its label polygons when they are given (sub-pixel) and from its
mask's pixel cracks otherwise; points on the image border are dropped (there the frame cuts the
region). Pixel positions ``(u, v)`` have pixel centres at integer coordinates; depths are mm.
"""

from __future__ import annotations

import numpy as np

from sunkit.cloud.project import mask_boundary_px, polygon_boundary_px

__all__ = ["class_polygons", "region_boundary_px", "outline_occlusion", "outline_occlusion_points"]


def class_polygons(polygons, cls: int) -> list[np.ndarray] | None:
    """The outlines of one class.

    Parameters
    ----------
    polygons : dict, list of LabelInstance or None
        ``{cls: [(K, 2) normalised polygon, ...]}`` or the label instances (as in
        :func:`sunkit.measure.measure_view`).
    cls : int
        Class index (0 disc_surface, 1 disc_edge).

    Returns
    -------
    list of (K, 2) float64 or None
        The class's polygons (normalised image coordinates); None when ``polygons`` is None or the
        dict has no entry for the class.
    """
    if polygons is None:
        return None
    if isinstance(polygons, dict):
        got = polygons.get(cls)
        return None if got is None else [np.asarray(p, dtype=np.float64) for p in got]
    out = [np.asarray(inst.polygon, dtype=np.float64) for inst in polygons if int(inst.cls) == cls]
    return out


def _offset_polygon(p: np.ndarray, d: float) -> np.ndarray:
    """Shift a closed polygon's vertices outwards by ``d`` px along their bisector normals."""
    if d == 0 or len(p) < 3:
        return p
    area = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    e = np.roll(p, -1, axis=0) - p
    n = np.column_stack([e[:, 1], -e[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    if area < 0:  # orientation: make n point outwards
        n = -n
    vn = n + np.roll(n, 1, axis=0)
    vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
    return p + d * vn


def region_boundary_px(
    mask: np.ndarray,
    polygons: list[np.ndarray] | None = None,
    *,
    offset_px: float = 0.0,
    image_size: tuple[int, int] | None = None,
    origin: tuple[int, int] = (0, 0),
) -> np.ndarray:
    """Sub-pixel boundary of a region, without points on the image border.

    Parameters
    ----------
    mask : (H, W) bool
        The region (used when ``polygons`` is None); a window of the image when ``origin`` is set.
    polygons : list of (K, 2) float or None
        Normalised YOLO-seg polygons of the region (sub-pixel outlines), preferred when given.
    offset_px : float, keyword-only
        Outward shift of polygon outlines (see ``MeasureConfig.boundary_offset_px``).
    image_size : (int, int) or None, keyword-only
        ``(width, height)`` of the whole image (default: the mask's own size).
    origin : (int, int), keyword-only
        Image pixel ``(x0, y0)`` of the mask's top-left pixel when the mask is a window of the image.

    Returns
    -------
    (K, 2) float64
        (u, v) pixel positions in the mask's frame; points within half a pixel of the image border
        are dropped (there the region is cut by the frame, not outlined).
    """
    h, w = mask.shape
    w_img, h_img = (w, h) if image_size is None else (int(image_size[0]), int(image_size[1]))
    ox, oy = float(origin[0]), float(origin[1])
    if polygons:
        polys = []
        for p in polygons:
            px = np.asarray(p, dtype=np.float64).reshape(-1, 2) * (w_img, h_img)
            polys.append(_offset_polygon(px, offset_px) / (w_img, h_img))
        uv = polygon_boundary_px(polys, w_img, h_img, step_px=1.0)
    else:
        uv = mask_boundary_px(mask) + (ox, oy)
    keep = (uv[:, 0] > 0.0) & (uv[:, 0] < w_img - 1.0) & (uv[:, 1] > 0.0) & (uv[:, 1] < h_img - 1.0)
    return uv[keep] - (ox, oy)


def outline_occlusion_points(
    depth_mm: np.ndarray, mask: np.ndarray, uv: np.ndarray, z_mm: np.ndarray, *, margin_mm: float,
    steps_px: tuple[float, ...] = (3.0, 6.0), skip: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per outline point: does a nearer surface hide it, and is there no depth beside it?

    For each outline point the depth is read ``steps_px`` outside it, along the direction from the
    mask's centroid through the point (pixels inside the mask, or inside ``skip``, are skipped). The
    point is *hidden* when one of those depths is nearer than the region's own depth there by more
    than ``margin_mm`` (a leaf, a stem or a neighbour's head in front of the disc), and *unknown*
    when none of them is a valid depth (an occluder nearer than the sensor's range, a depth hole, or
    a background beyond the range).

    Parameters
    ----------
    depth_mm : (H, W) float
        Depth image, mm (0 or NaN = no depth).
    mask : (H, W) bool
        The region, in the same frame.
    uv : (K, 2) float
        Outline points (u, v), pixels in the same frame.
    z_mm : (K,) float
        The region's depth (camera z) at each outline point, mm.
    margin_mm : float
        How much nearer an occluder must be.
    steps_px : tuple of float, keyword-only
        Distances outside the outline at which the depth is read, pixels.
    skip : (H, W) bool or None, keyword-only
        Further pixels that are not read (e.g. the other class mask of the same head).

    Returns
    -------
    hidden, unknown : (K,) bool
        Per outline point (a point is never both).
    """
    k = len(uv)
    if k == 0 or not mask.any():
        return np.zeros(k, bool), np.zeros(k, bool)
    h, w = depth_mm.shape
    ys, xs = np.nonzero(mask)
    d = np.asarray(uv, np.float64) - (xs.mean(), ys.mean())
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    inside = mask if skip is None else (mask | skip)
    hidden = np.zeros(k, bool)
    unknown = np.ones(k, bool)
    for step in steps_px:
        q = np.rint(uv + step * d).astype(np.int64)
        q[:, 0] = q[:, 0].clip(0, w - 1)
        q[:, 1] = q[:, 1].clip(0, h - 1)
        z_out = depth_mm[q[:, 1], q[:, 0]]
        ok = np.isfinite(z_out) & (z_out > 0) & ~inside[q[:, 1], q[:, 0]]
        unknown &= ~ok
        hidden |= ok & (z_out < np.asarray(z_mm) - margin_mm)
    return hidden, unknown & ~hidden


def outline_occlusion(
    depth_mm: np.ndarray, mask: np.ndarray, uv: np.ndarray, z_mm: np.ndarray, *, margin_mm: float,
    steps_px: tuple[float, ...] = (3.0, 6.0),
) -> tuple[float, float]:
    """Shares of a region's outline that a nearer surface hides, and that have no depth beside them.

    The shares of :func:`outline_occlusion_points` (the per-point test), whose parameters these are:
    ``depth_mm`` (H, W) mm, ``mask`` (H, W) bool, ``uv`` (K, 2) px, ``z_mm`` (K,) mm, ``margin_mm``
    and ``steps_px``.

    Returns
    -------
    hidden, unknown : float
        Fractions of the K points, in [0, 1] (0, 0 for an empty outline).
    """
    if len(uv) == 0 or not mask.any():
        return 0.0, 0.0
    hidden, unknown = outline_occlusion_points(depth_mm, mask, uv, z_mm, margin_mm=margin_mm, steps_px=steps_px)
    return float(hidden.mean()), float(unknown.mean())
