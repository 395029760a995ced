"""From pixels to camera rays and 3-D points: back-projection and mask boundaries.

Conventions: pixel centres sit at integer coordinates (OpenCV), ``u`` is the column (x, right) and
``v`` the row (y, down); a depth image stores the z coordinate (along the optical axis), not the
range along the ray. Points are ``(N, 3) float64`` millimetres in the camera frame (x right, y down,
z forward).
"""

from __future__ import annotations

import cv2
import numpy as np

from sunkit.errors import ValidationError

__all__ = [
    "pixel_rays",
    "back_project",
    "valid_depth",
    "mask_boundary_px",
    "polygon_boundary_px",
    "touches_border",
]


def _k(intrinsics) -> tuple[float, float, float, float]:
    return float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.cx), float(intrinsics.cy)


def pixel_rays(uv: np.ndarray, intrinsics) -> np.ndarray:
    """Viewing rays through pixel positions, scaled to unit z.

    Parameters
    ----------
    uv : (N, 2) float
        Pixel positions (column, row); integer values are pixel centres.
    intrinsics : sunkit.io.Intrinsics
        Pinhole camera.

    Returns
    -------
    (N, 3) float64
        Ray directions ``((u - cx) / fx, (v - cy) / fy, 1)``: the point at depth ``z`` mm on the ray
        is ``z * ray``.
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    fx, fy, cx, cy = _k(intrinsics)
    rays = np.empty((len(uv), 3))
    rays[:, 0] = (uv[:, 0] - cx) / fx
    rays[:, 1] = (uv[:, 1] - cy) / fy
    rays[:, 2] = 1.0
    return rays


def valid_depth(depth_mm: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels holding a measurement (finite and > 0)."""
    d = np.asarray(depth_mm)
    with np.errstate(invalid="ignore"):
        return np.isfinite(d) & (d > 0)


def back_project(
    depth_mm: np.ndarray,
    mask: np.ndarray | None,
    intrinsics,
    *,
    erode_px: int = 0,
    flying_mm: float | None = None,
    return_pixels: bool = False,
):
    """Back-project the valid depth pixels inside a mask to 3-D points.

    Parameters
    ----------
    depth_mm : (H, W) float
        Depth in millimetres (z along the optical axis); 0, negative or NaN = no measurement. Use
        ``Capture.depth_mm()`` to convert sensor units with ``depth_scale``.
    mask : (H, W) bool or None
        Region to keep (None = the whole image).
    intrinsics : sunkit.io.Intrinsics
        Pinhole camera of the depth-aligned image.
    erode_px : int, keyword-only
        Erode the mask by this many pixels first (3x3 cross steps) to drop border pixels.
    flying_mm : float or None, keyword-only
        When set, drop pixels whose depth differs from any valid 4-neighbour by more than this
        (flying pixels at depth discontinuities).
    return_pixels : bool, keyword-only
        Also return the (N, 2) int (row, col) pixel index of each point.

    Returns
    -------
    points : (N, 3) float64
        Millimetres, camera frame.
    pixels : (N, 2) int64
        Only when ``return_pixels``: (row, col) of each point.
    """
    d = np.asarray(depth_mm, dtype=np.float64)
    if d.ndim != 2:
        raise ValidationError(f"back_project: depth_mm must be (H, W), got shape {d.shape}")
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        if m.shape != d.shape:
            raise ValidationError(f"back_project: mask shape {m.shape} does not match depth shape {d.shape}")
        if erode_px > 0:
            kernel = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
            m = cv2.erode(m.astype(np.uint8), kernel, iterations=int(erode_px)).astype(bool)
        if flying_mm is not None:
            m &= ~_flying(d, float(flying_mm))
        rows, cols = np.nonzero(m)  # only the region's pixels are tested (cheap for small masks)
        z = d[rows, cols]
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(z) & (z > 0)
        rows, cols, z = rows[ok], cols[ok], z[ok]
    else:
        keep = valid_depth(d)
        if flying_mm is not None:
            keep &= ~_flying(d, float(flying_mm))
        rows, cols = np.nonzero(keep)
        z = d[rows, cols]
    fx, fy, cx, cy = _k(intrinsics)
    pts = np.column_stack([(cols - cx) / fx * z, (rows - cy) / fy * z, z])
    if return_pixels:
        return pts, np.column_stack([rows, cols]).astype(np.int64)
    return pts


def _flying(d: np.ndarray, jump_mm: float) -> np.ndarray:
    """(H, W) bool: valid pixels with a 4-neighbour (valid or not) more than ``jump_mm`` away."""
    valid = valid_depth(d)
    dz = np.where(valid, d, np.inf)
    out = np.zeros(d.shape, dtype=bool)
    for axis in (0, 1):
        with np.errstate(invalid="ignore"):  # inf - inf between two invalid pixels
            diff = np.abs(np.diff(dz, axis=axis))
        diff = np.where(np.isnan(diff), np.inf, diff)
        big = diff > jump_mm
        if axis == 0:
            out[:-1] |= big
            out[1:] |= big
        else:
            out[:, :-1] |= big
            out[:, 1:] |= big
    return out & valid


def mask_boundary_px(mask: np.ndarray) -> np.ndarray:
    """Sub-pixel boundary points of a raster mask: the midpoints of its pixel cracks.

    A rasterised region holds the pixels whose centres lie inside it, so its true boundary crosses
    each segment between an inside and an outside pixel centre; the midpoint of that segment is an
    unbiased estimate (error within +-0.5 px), whereas the centres of the boundary pixels sit on
    average half a pixel inside (a diameter bias of one pixel). Holes contribute their cracks too;
    pixels outside the image count as outside.

    Parameters
    ----------
    mask : (H, W) bool

    Returns
    -------
    (K, 2) float64
        (u, v) = (column, row) positions, unordered.
    """
    full = np.asarray(mask, dtype=bool)
    rows = np.flatnonzero(full.any(axis=1))
    if len(rows) == 0:
        return np.zeros((0, 2))
    cols = np.flatnonzero(full.any(axis=0))
    r0, c0 = rows[0], cols[0]
    m = np.pad(full[r0 : rows[-1] + 1, c0 : cols[-1] + 1], 1)  # crop to the bounding box, pad outside
    # padded index i is crop index i - 1; a crack between padded i and i + 1 sits at crop i - 0.5
    r, c = np.nonzero(m[1:, :] != m[:-1, :])
    pv = np.column_stack([c - 1.0 + c0, r - 0.5 + r0])
    r2, c2 = np.nonzero(m[:, 1:] != m[:, :-1])
    pu = np.column_stack([c2 - 0.5 + c0, r2 - 1.0 + r0])
    return np.concatenate([pu, pv], axis=0)


def polygon_boundary_px(polygons, width: int, height: int, *, step_px: float = 1.0) -> np.ndarray:
    """Densified boundary points of normalised polygons, in pixels.

    Parameters
    ----------
    polygons : sequence of (K, 2) float
        Polygons with xy normalised to [0, 1] by width and height (YOLO-seg). As in
        ``sunkit.io.rasterize_labels``, continuous coordinate ``x * width`` puts pixel ``i`` on
        ``[i, i + 1)``, so its centre is at ``i + 0.5``; the result is shifted by -0.5 px to the
        OpenCV convention of the intrinsics (centres at integers).
    width, height : int
        Image size in pixels.
    step_px : float, keyword-only
        Maximum spacing of the returned points along each edge.

    Returns
    -------
    (K, 2) float64
        (u, v) pixel positions (centres at integers) along all polygon edges (closed), unordered
        between polygons.
    """
    out = []
    for poly in polygons:
        p = np.asarray(poly, dtype=np.float64).reshape(-1, 2) * (float(width), float(height))
        if len(p) == 0:
            continue
        q = np.roll(p, -1, axis=0)
        seg = np.linalg.norm(q - p, axis=1)
        n = np.maximum(1, np.ceil(seg / step_px).astype(int))
        idx = np.repeat(np.arange(len(p)), n)
        frac = np.concatenate([np.arange(k) / k for k in n])
        out.append(p[idx] + (q[idx] - p[idx]) * frac[:, None] - 0.5)
    if not out:
        return np.zeros((0, 2))
    return np.concatenate(out, axis=0)


def touches_border(mask: np.ndarray, *, margin_px: int = 1) -> bool:
    """True when the mask has a pixel within ``margin_px`` of the image border."""
    m = np.asarray(mask, dtype=bool)
    k = max(1, int(margin_px))
    return bool(m[:k].any() or m[-k:].any() or m[:, :k].any() or m[:, -k:].any())
