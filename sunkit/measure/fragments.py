"""Stray mask fragments: pieces of a class mask lying at another depth than the region itself, or
at none.

A segmentation model's stray pixels on the background would widen a region's outline; they are
told apart from a piece of the head cut off by a petal by their depth (mm), compared with the
depth range of the class's largest fragment.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["drop_stray_fragments"]


def drop_stray_fragments(
    masks: np.ndarray,
    depth: np.ndarray,
    fx: float,
    polygons=None,
    *,
    mm_per_unit: float = 1.0,
    margin: float = 0.6,
    image_size: tuple[int, int] | None = None,
    origin: tuple[int, int] = (0, 0),
    drop_no_depth: bool = False,
) -> tuple[np.ndarray, object, int]:
    """Remove mask fragments that lie at another depth than the region's largest fragment.

    Parameters
    ----------
    masks : (C, H, W) bool
        The masks, or a window of them holding every mask pixel (see ``origin``).
    depth : (H, W) array
        Depth image (the same window); ``depth * mm_per_unit`` is millimetres, 0 = no measurement.
    fx : float
        Focal length in pixels (turns the fragment's size in pixels into mm).
    polygons : dict, list of LabelInstance or None
        Outlines of the masks (as in :func:`measure_view`); polygons lying mostly on a dropped
        fragment are dropped too.
    mm_per_unit : float, keyword-only
        Millimetres per depth unit.
    margin : float, keyword-only
        See ``MeasureConfig.stray_margin`` (0 keeps everything).
    image_size : (int, int) or None, keyword-only
        ``(width, height)`` of the whole image the polygons are normalised to (default: the masks' size).
    origin : (int, int), keyword-only
        Image pixel ``(x0, y0)`` of the window's top-left pixel.
    drop_no_depth : bool, keyword-only
        Also drop fragments (other than the largest) without any depth pixel
        (``MeasureConfig.stray_drop_no_depth``); else they are kept.

    Returns
    -------
    masks : (C, H, W) bool
        A copy without the stray fragments (the input itself when nothing was dropped).
    polygons
        The same container type without the dropped outlines.
    n_dropped : int
        Number of fragments removed.
    """
    if margin <= 0:
        return masks, polygons, 0
    hw, ww = masks.shape[1:]
    w, h = (ww, hw) if image_size is None else (int(image_size[0]), int(image_size[1]))
    x0, y0 = int(origin[0]), int(origin[1])
    info = {}  # class -> (labels, main label, per-fragment depths in mm)
    depth_main: list[float] = []
    for c in range(masks.shape[0]):
        if not masks[c].any():
            continue
        n, lab, stats, _ = cv2.connectedComponentsWithStats(masks[c].astype(np.uint8), connectivity=8)
        main = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        sel = lab > 0
        labs = lab[sel]
        z = depth[sel].astype(np.float64) * mm_per_unit
        ok = np.isfinite(z) & (z > 0)
        labs, z = labs[ok], z[ok]
        order = np.argsort(labs, kind="stable")
        labs, z = labs[order], z[order]
        cuts = np.searchsorted(labs, np.arange(1, n + 1))
        per = {k: z[cuts[k - 1] : cuts[k]] for k in range(1, n)}
        if len(per[main]) < 10:
            continue
        depth_main.append(float(np.median(per[main])))
        if n > 2:  # more than one fragment: candidates to drop
            info[c] = (lab, main, per)
    if not info:
        return masks, polygons, 0
    # the head size: the long side of the box around every region, in mm at the regions' depth
    rows = np.flatnonzero(masks.any(0).any(1))
    cols = np.flatnonzero(masks.any(0).any(0))
    size_mm = max(rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1) * float(np.median(depth_main)) / fx
    pad = max(50.0, margin * size_mm)
    out, dropped, n_dropped = masks, {}, 0
    for c, (lab, main, per) in info.items():
        lo, hi = np.percentile(per[main], [1, 99])
        # a fragment without depth (a speck on the sky) cannot lie at the head's depth: its outline
        # placed on the head's fitted surface would land far from the head
        bad = [k for k, z in per.items()
               if k != main and (not lo - pad <= float(np.median(z)) <= hi + pad if len(z) else drop_no_depth)]
        if bad:
            if out is masks:
                out = masks.copy()
            gone = np.isin(lab, bad)
            out[c] &= ~gone
            dropped[c] = gone
            n_dropped += len(bad)
    if dropped and polygons is not None:
        from sunkit.io import rasterize_polygons  # the io package loads pandas: only when needed

        def keep(cls: int, poly) -> bool:
            if cls not in dropped:
                return True
            px = rasterize_polygons([np.asarray(poly, dtype=np.float64).reshape(-1, 2) * (w, h)], h, w)
            area = int(px.sum())
            inside = px[y0 : y0 + hw, x0 : x0 + ww] & dropped[cls]
            return area == 0 or int(inside.sum()) * 2 <= area

        if isinstance(polygons, dict):
            polygons = {c: [q for q in ps if keep(int(c), q)] for c, ps in polygons.items()}
        else:
            polygons = [inst for inst in polygons if keep(int(inst.cls), inst.polygon)]
    return out, polygons, n_dropped
