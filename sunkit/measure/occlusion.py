"""Measuring through occlusion: a mask merged with a neighbour's head, split by depth.

In a field capture a neighbour's head of the same class can touch the target's mask in the image,
so that the two heads form one region. They seldom lie at one depth: the pixels whose depth departs
from the target's disc surface by more than a margin are the neighbour's, and are removed before
the region is measured (:func:`depth_split`). The target is the largest region whose neighbouring
pixels are joined by small depth steps (its *core*); a depth jump larger than ``jump_mm`` between
neighbouring pixels separates the two heads.

Depths are millimetres (camera z); pixel positions are those of the window the masks are in.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from sunkit.cloud.height_surface import fit_height_surface
from sunkit.cloud.project import back_project, pixel_rays, valid_depth
from sunkit.errors import MeasurementError

__all__ = ["DepthSplit", "depth_core", "depth_split", "open_split_mask"]

_MIN_REMOVED_PX = 30  # a smaller departing region is depth noise, not a neighbour's head


@dataclass(frozen=True)
class DepthSplit:
    """The outcome of :func:`depth_split`.

    Attributes
    ----------
    mask : (H, W) bool
        The target's region: the input mask without the departing pixels.
    removed : (H, W) bool
        The pixels removed (a neighbour's head at another depth).
    removed_fraction : float
        ``removed`` in pixels over the input mask's pixels, in [0, 1].
    """

    mask: np.ndarray
    removed: np.ndarray
    removed_fraction: float


def depth_core(depth_mm: np.ndarray, mask: np.ndarray, *, jump_mm: float) -> tuple[np.ndarray, int]:
    """The largest part of a region whose neighbouring depth pixels differ by at most ``jump_mm``.

    A pixel with a 4-neighbour (in the mask, with depth) more than ``jump_mm`` away in depth is a
    barrier; the core is the largest 4-connected component of the other depth pixels.

    Parameters
    ----------
    depth_mm : (H, W) float
        Depth, mm (0 or NaN = none).
    mask : (H, W) bool
        The region.
    jump_mm : float, keyword-only
        Largest depth step between neighbouring pixels of one surface, mm.

    Returns
    -------
    core : (H, W) bool
        The core's pixels (all False when the region has no depth).
    n_candidates : int
        Depth pixels of the region that are not barriers (the core's share of them says whether the
        region is one surface).
    """
    ok = mask & valid_depth(depth_mm)
    z = np.where(ok, depth_mm, 0.0)
    bar = np.zeros_like(ok)
    for dy, dx in ((0, 1), (1, 0)):
        a = ok[: ok.shape[0] - dy, : ok.shape[1] - dx]
        b = ok[dy:, dx:]
        step = np.abs(z[dy:, dx:] - z[: z.shape[0] - dy, : z.shape[1] - dx]) > jump_mm
        jump = a & b & step
        bar[: ok.shape[0] - dy, : ok.shape[1] - dx] |= jump
        bar[dy:, dx:] |= jump
    cand = ok & ~bar
    n = int(cand.sum())
    if n == 0:
        return cand, 0
    k, lab, stats, _ = cv2.connectedComponentsWithStats(cand.astype(np.uint8), connectivity=4)
    main = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return lab == main, n


def depth_split(
    depth_mm: np.ndarray,
    mask: np.ndarray,
    intrinsics,
    *,
    margin_mm: float,
    jump_mm: float,
    min_share: float,
    robust_iters: int = 5,
    count_barriers: bool = False,
) -> DepthSplit | None:
    """Remove the part of a disc mask that lies at another depth than the disc (a merged neighbour).

    The region's core (:func:`depth_core`) holds the target's disc when the region is one surface
    (nothing to do when it holds all but ``min_share`` of the region's non-barrier depth pixels, or
    with ``count_barriers`` of all its depth pixels).
    Otherwise a robust quadric is fitted to the core's points; every depth pixel of the region more
    than ``margin_mm`` from it along its line of sight (or whose ray misses it) departs; the
    departing pixels, opened by a 3 x 3 square against isolated noise, are removed, with the pieces
    of the region they cut off from the core that have no depth of the disc's own.

    Parameters
    ----------
    depth_mm : (H, W) float
        Depth, mm (0 or NaN = none).
    mask : (H, W) bool
        The region (e.g. the disc_surface mask of a front view).
    intrinsics : sunkit.io.Intrinsics
        Of the same window (pixel rays).
    margin_mm : float, keyword-only
        How far from the disc surface a pixel departs, mm.
    jump_mm : float, keyword-only
        Depth step between neighbouring pixels that separates two surfaces, mm.
    min_share : float, keyword-only
        Smallest share of the region's pixels worth removing; a smaller departure is left alone.
    robust_iters : int, keyword-only
        IRLS rounds of the core's surface fit.
    count_barriers : bool, keyword-only
        Count the region's barrier pixels (:func:`depth_core`) with its other depth pixels outside
        the core when deciding whether anything departs (a thin spill onto a nearer surface is
        mostly barrier); by default only the non-barrier ones count.

    Returns
    -------
    DepthSplit or None
        The split, or None when nothing departs (or too little to count).
    """
    n_mask = int(mask.sum())
    if n_mask == 0:
        return None
    core, n_cand = depth_core(depth_mm, mask, jump_mm=jump_mm)
    n_core = int(core.sum())
    ok = mask & valid_depth(depth_mm)
    n_out = (int(ok.sum()) if count_barriers else n_cand) - n_core
    if n_cand == 0 or n_out <= min_share * n_mask or n_core < 50:
        return None
    try:
        surf = fit_height_surface(back_project(depth_mm, core, intrinsics), degree=2, iters=robust_iters,
                                  max_points=6000)
    except MeasurementError:
        return None
    ys, xs = np.nonzero(ok)
    pts, hit = surf.intersect_rays(pixel_rays(np.column_stack([xs, ys]).astype(np.float64), intrinsics))
    away = ~hit | (np.abs(depth_mm[ys, xs] - pts[:, 2]) > margin_mm)
    far = np.zeros_like(mask)
    far[ys[away], xs[away]] = True
    far = cv2.morphologyEx(far.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)
    if int(far.sum()) < _MIN_REMOVED_PX:
        return None
    # the rest of the region: its pieces joined to the disc (8-connected) keep, others go with the
    # neighbour unless they hold depth pixels of the disc surface
    rest = mask & ~far
    k, lab, stats, _ = cv2.connectedComponentsWithStats(rest.astype(np.uint8), connectivity=8)
    on_disc = np.bincount(lab[ok & ~far], minlength=k)
    keep = on_disc >= np.maximum(10, 0.01 * n_core)
    keep[0] = False
    kept = keep[lab] & rest
    removed = mask & ~kept
    share = float(removed.sum()) / n_mask
    if share < min_share or int(removed.sum()) < _MIN_REMOVED_PX or not kept.any():
        return None
    return DepthSplit(mask=kept, removed=removed, removed_fraction=share)


def open_split_mask(mask: np.ndarray, frac: float) -> np.ndarray:
    """The region a depth split kept without the bridges that joined it to the removed neighbour.

    The split keeps whatever lies at the disc's depth, which can include a strip (a stem between
    the two heads) that the disc's outline would then run round. An opening (erosion, then
    dilation) by a disc of radius ``frac`` times half the region's equivalent diameter removes
    parts narrower than that disc and leaves the disc itself; the largest 8-connected part is kept.

    Parameters
    ----------
    mask : (H, W) bool
        The kept region (:attr:`DepthSplit.mask`).
    frac : float
        Radius of the opening disc over the region's equivalent radius, sqrt(area / pi); 0 = off.

    Returns
    -------
    (H, W) bool
        The opened region (``mask`` itself when ``frac`` is 0 or the opening would leave nothing).
    """
    n = int(mask.sum())
    r = int(round(frac * np.sqrt(n / np.pi))) if frac > 0 else 0
    if r < 1:
        return mask
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    opened = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, kernel)
    k, lab, stats, _ = cv2.connectedComponentsWithStats(opened, connectivity=8)
    if k < 2:
        return mask
    return lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
