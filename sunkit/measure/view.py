"""The per-capture measurement chain: masks + depth -> one ViewMeasurement.

Front view (class 0, disc surface)::

    interior depth (eroded mask, organised pixel-neighbourhood outlier test)
    -> robust quadric disc surface (IRLS, Tukey) -> fill + PCA pose of the completed disc
    -> sub-pixel mask boundary (pixel cracks, or label polygons) intersected with the surface
    -> ellipse fitted to the outer envelope (petal dents ignored); hull and circle beside it

Side view (class 1, disc edge; class 0 when visible)::

    interior band depth -> starting head axis (the disc-surface normal of this view when enough
    disc is visible, else a coarse search of the band's cylinder axis, screened on the outline)
    -> band cone (cylinder with taper) with that axis -> band outline intersected with the cone
    -> axis corrected until the outline's two boundary curves are planar (Hough-like tilt search)
    -> thickness = distance between the two envelope planes of the outline (occlusion only ever
       shortens the band) -> diameter from the silhouette angle and the band's nearest depth

Failures that leave no trustworthy number (empty mask, no depth in the mask, no edge visible in a
side view, a fit that does not converge, an implausible size) are *returned* as a ViewMeasurement
with ``status="failed"`` and the reason in ``error``; :func:`measure_view` raises only for
malformed arguments (``ValidationError``: wrong mask shape, unknown view).
"""

from __future__ import annotations

import logging
from dataclasses import replace

import cv2
import numpy as np

from sunkit.cloud.denoise import depth_inliers
from sunkit.cloud.fastnp import quantile
from sunkit.cloud.fill import fill
from sunkit.cloud.pose import standardize_pose
from sunkit.cloud.project import (
    back_project,
    mask_boundary_px,
    pixel_rays,
    polygon_boundary_px,
    touches_border,
    valid_depth,
)
from sunkit.cloud.surface import _grid_axis, band_frame, cross3, fit_cylinder, fit_height_surface
from sunkit.errors import MeasurementError, ValidationError
from sunkit.measure.config import MeasureConfig
from sunkit.measure.diameter import hull_diameter, measure_diameter, plane_coordinates
from sunkit.measure.results import ViewMeasurement
from sunkit.measure.thickness import (
    cylindrical_coordinates,
    fit_band_planes,
    measure_thickness,
    visible_theta_max,
)
from sunkit.measure.tilt import disc_tilt

__all__ = ["measure_view", "region_boundary_px", "drop_stray_fragments", "outline_occlusion"]

log = logging.getLogger(__name__)

SURFACE, EDGE = 0, 1


def _class_polygons(polygons, cls: int) -> list[np.ndarray] | None:
    """Polygons of one class from a dict {cls: [poly, ...]} or a list of LabelInstance."""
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
        bad = [k for k, z in per.items() if k != main and len(z) and not lo - pad <= float(np.median(z)) <= hi + pad]
        if bad:
            if out is masks:
                out = masks.copy()
            gone = np.isin(lab, bad)
            out[c] &= ~gone
            dropped[c] = gone
            n_dropped += len(bad)
    if dropped and polygons is not None:
        from sunkit.io import rasterize_polygons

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


def _roi(masks: np.ndarray, pad_px: int) -> tuple[int, int, int, int]:
    """Rows ``y0:y1`` and columns ``x0:x1`` of the masks' union bounding box grown by ``pad_px``
    (clipped to the image); the whole image when every mask is empty."""
    _, h, w = masks.shape
    union = masks.any(0)
    rows = np.flatnonzero(union.any(1))
    if len(rows) == 0:
        return 0, h, 0, w
    cols = np.flatnonzero(union.any(0))
    return (max(int(rows[0]) - pad_px, 0), min(int(rows[-1]) + pad_px + 1, h),
            max(int(cols[0]) - pad_px, 0), min(int(cols[-1]) + pad_px + 1, w))


class _Run:
    """Mutable scratch of one measurement (flags collected along the way)."""

    def __init__(self, capture, masks, view, cfg, polygons):
        # every step is local to the regions: work in the window around them (an organised image
        # keeps its geometry under cropping when the principal point moves with the window)
        h, w = masks.shape[1:]
        pad = max(16, cfg.outlier_window_px // 2 + cfg.erode_px + 2)
        y0, y1, x0, x1 = _roi(masks, pad)
        self.image_size = (w, h)
        self.origin = (x0, y0)
        self.border = [touches_border(m) for m in masks]  # against the whole image's border
        intr = capture.intrinsics
        self.intr = replace(intr, cx=intr.cx - x0, cy=intr.cy - y0, width=x1 - x0, height=y1 - y0)
        self.depth = capture.depth[y0:y1, x0:x1].astype(np.float64) * intr.mm_per_unit
        self.masks = masks[:, y0:y1, x0:x1]
        self.view = view
        self.cfg = cfg
        self.polygons = polygons
        self.flags: list[str] = []
        self.n_points = 0
        self.fill_fraction = float("nan")
        self._boundary: dict[int, np.ndarray] = {}

    def flag(self, name: str) -> None:
        if name not in self.flags:
            self.flags.append(name)

    def region_checks(self, cls: int) -> None:
        mask = self.masks[cls]
        n = int(mask.sum())
        self.fill_fraction = float(np.count_nonzero(valid_depth(self.depth[mask])) / n) if n else 0.0
        if self.fill_fraction < self.cfg.min_fill:
            self.flag("low_depth_fill")
        if self.border[cls]:
            self.flag("mask_touches_border")

    def interior_points(self, mask: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.cfg
        inl = depth_inliers(
            self.depth, mask, erode_px=cfg.erode_px, window_px=cfg.outlier_window_px, k_mad=cfg.outlier_k_mad,
            min_jump_mm=cfg.outlier_min_mm,
        )
        n = int(inl.sum())
        if n < cfg.min_points:
            # small regions: fall back to every valid pixel before giving up
            inl = mask & valid_depth(self.depth)
            n = int(inl.sum())
        if n < cfg.min_points:
            self.flag("too_few_points")
            raise MeasurementError(
                f"only {n} valid depth points inside the {name} mask ({int(mask.sum())} px); need at least "
                f"{cfg.min_points}"
            )
        return back_project(self.depth, inl, self.intr), inl

    def boundary(self, mask: np.ndarray, cls: int) -> np.ndarray:
        if cls not in self._boundary:
            polys = _class_polygons(self.polygons, cls)
            self._boundary[cls] = region_boundary_px(mask, polys, offset_px=self.cfg.boundary_offset_px,
                                                     image_size=self.image_size, origin=self.origin)
        return self._boundary[cls]


def _method(cfg: MeasureConfig, view: str) -> str:
    if view == "front":
        return f"boundary={cfg.boundary};surface={cfg.surface};diameter={cfg.diameter_method}"
    return (
        f"boundary={cfg.boundary};axis={cfg.axis};band={cfg.band_model};thickness={cfg.thickness_method};"
        f"diameter={cfg.side_diameter_method}"
    )


def _plausibility(run: _Run, diameter: float, thickness: float) -> None:
    """Flag and fail sizes outside the plausible ranges (a number known to be wrong is not kept)."""
    why = []
    lo, hi = run.cfg.diameter_range_mm
    if np.isfinite(diameter) and not lo <= diameter <= hi:
        run.flag("implausible_diameter")
        why.append(f"diameter {diameter:.1f} mm outside {lo:g}-{hi:g} mm")
    lo, hi = run.cfg.thickness_range_mm
    if np.isfinite(thickness) and not lo <= thickness <= hi:
        run.flag("implausible_thickness")
        why.append(f"thickness {thickness:.1f} mm outside {lo:g}-{hi:g} mm")
    elif np.isfinite(thickness) and np.isfinite(diameter) and thickness > run.cfg.max_thickness_ratio * diameter:
        run.flag("implausible_thickness")
        why.append(f"thickness {thickness:.1f} mm exceeds {run.cfg.max_thickness_ratio:g} x the band width "
                   f"{diameter:.1f} mm")
    if why:
        raise MeasurementError("implausible size: " + "; ".join(why))


def outline_occlusion(
    depth_mm: np.ndarray, mask: np.ndarray, uv: np.ndarray, z_mm: np.ndarray, *, margin_mm: float,
    steps_px: tuple[float, ...] = (3.0, 6.0),
) -> tuple[float, float]:
    """Shares of a region's outline that a nearer surface hides, and that have no depth beside them.

    For each outline point the depth is read ``steps_px`` outside it, along the direction from the
    mask's centroid through the point (pixels inside the mask are skipped). The point is *hidden*
    when one of those depths is nearer than the region's own depth there by more than
    ``margin_mm`` (a leaf or a stem in front of the disc), and *unknown* when none of them is a
    valid depth (an occluder nearer than the sensor's range, or a depth hole).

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

    Returns
    -------
    hidden, unknown : float
        Fractions of the K points, in [0, 1] (0, 0 for an empty outline).
    """
    if len(uv) == 0 or not mask.any():
        return 0.0, 0.0
    h, w = depth_mm.shape
    ys, xs = np.nonzero(mask)
    d = np.asarray(uv, np.float64) - (xs.mean(), ys.mean())
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    hidden = np.zeros(len(uv), bool)
    unknown = np.ones(len(uv), bool)
    for step in steps_px:
        q = np.rint(uv + step * d).astype(np.int64)
        q[:, 0] = q[:, 0].clip(0, w - 1)
        q[:, 1] = q[:, 1].clip(0, h - 1)
        z_out = depth_mm[q[:, 1], q[:, 0]]
        ok = np.isfinite(z_out) & (z_out > 0) & ~mask[q[:, 1], q[:, 0]]
        unknown &= ~ok
        hidden |= ok & (z_out < np.asarray(z_mm) - margin_mm)
    return float(hidden.mean()), float(unknown.mean())


def _measure_front(run: _Run) -> dict:
    cfg = run.cfg
    S = run.masks[SURFACE]
    if not S.any():
        raise MeasurementError("the disc_surface mask is empty (0 px): no disc surface to measure")
    run.region_checks(SURFACE)
    pts, inl = run.interior_points(S, "disc_surface")
    run.n_points = len(pts)
    surf = fit_height_surface(pts, degree=2 if cfg.surface == "quadric" else 1, iters=cfg.robust_iters)
    cloud, _ = fill(S, run.intr, surf, depth_mm=run.depth, inliers=inl)
    pose = standardize_pose(cloud)
    normal = pose.normal
    if cfg.boundary == "contour":
        uv = run.boundary(S, SURFACE)
        bnd, hit = surf.intersect_rays(pixel_rays(uv, run.intr))
        bnd = bnd[hit]
        hidden, _ = outline_occlusion(run.depth, S, uv[hit], bnd[:, 2], margin_mm=cfg.occluder_margin_mm)
        if hidden >= cfg.max_hidden_outline:
            run.flag("outline_occluded")
    else:  # plain: the outermost measured points
        ring = inl & ~cv2.erode(inl.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        bnd = back_project(run.depth, ring, run.intr)
    px_mm = float(np.median(pts[:, 2])) / run.intr.fx  # one pixel at the disc's distance
    res = measure_diameter(
        bnd, normal=normal, method=cfg.diameter_method, inner_k=cfg.ellipse_inner_k,
        envelope_tol_mm=cfg.envelope_tol_px * px_mm,
    )
    cam, hor = disc_tilt(surf.mean_normal())
    _plausibility(run, res.diameter_mm, float("nan"))
    return dict(
        diameter_mm=res.diameter_mm,
        hull_diameter_mm=res.hull_diameter_mm,
        circle_diameter_mm=res.circle_diameter_mm,
        ellipse_major_mm=res.ellipse_major_mm,
        ellipse_minor_mm=res.ellipse_minor_mm,
        tilt_camera_deg=cam,
        tilt_horizontal_deg=hor,
        axis_source="disc",
    )


def _disc_axis(run: _Run, band_centroid: np.ndarray) -> np.ndarray | None:
    """Disc-surface normal of this (side) view, oriented out of the disc face; None if too little."""
    cfg = run.cfg
    S = run.masks[SURFACE]
    if not S.any():
        return None
    inl = depth_inliers(
        run.depth, S, erode_px=cfg.erode_px, window_px=cfg.outlier_window_px, k_mad=cfg.outlier_k_mad,
        min_jump_mm=cfg.outlier_min_mm,
    )
    need = cfg.min_disc_points_axis if cfg.axis == "auto" else cfg.min_points
    if int(inl.sum()) < need:
        return None
    pts = back_project(run.depth, inl, run.intr)
    try:
        # a plane's normal from an even subset: 4000 points fix it far below a pixel's worth
        surf = fit_height_surface(pts, degree=1, iters=cfg.robust_iters, max_points=4000)
    except MeasurementError:
        return None
    n = surf.mean_normal()
    if np.dot(pts.mean(0) - band_centroid, n) < 0:
        n = -n
    return n


def _measure_side(run: _Run) -> dict:
    cfg = run.cfg
    E = run.masks[EDGE]
    if not E.any():
        run.flag("no_edge_visible")
        raise MeasurementError("no disc_edge pixels in the side view: the rim band is not visible")
    run.region_checks(EDGE)
    pts, inl = run.interior_points(E, "disc_edge")
    run.n_points = len(pts)
    cen = pts.mean(0)
    px_mm = float(np.linalg.norm(cen)) / run.intr.fx  # one pixel at the band's distance
    tol = max(px_mm, 0.2)
    taper = cfg.band_model == "cone"
    band = None
    rays = None
    withhold = False
    if cfg.axis == "pca":
        axis, source = standardize_pose(pts).normal, "pca"
    else:
        disc_axis = _disc_axis(run, cen) if cfg.axis in ("auto", "disc") else None
        if disc_axis is None and cfg.axis == "disc":
            raise MeasurementError("axis='disc' but too little disc surface is visible in the side view")
        source = "disc" if disc_axis is not None else "band"
        if source == "band":
            run.flag("axis_from_band")
            # too few band points to find the axis from the band alone: the silhouette diameter is
            # still reported, the thickness is withheld (NaN, flagged)
            withhold = len(pts) < cfg.min_band_points_axis
        # the axis search fits the band surface many times: an even subset of the points suffices
        # there, and the band of the chosen axis is refitted to all of them below
        step = -(-len(pts) // cfg.axis_search_points) if cfg.axis_search_points else 1
        sp = pts[::step]
        cands = [disc_axis] if disc_axis is not None else []
        if source == "band":
            cands.append(fit_cylinder(pts, taper=taper).axis if cfg.axis_refine_iters == 0 else _grid_axis(pts))
            if cfg.axis_refine_iters > 0:
                cands += _side_axis_candidates(pts)
        uv = run.boundary(E, EDGE) if cfg.boundary == "contour" else None
        rays = pixel_rays(uv, run.intr) if uv is not None else None
        if rays is not None and len(cands) > 2:
            # screen the starting axes cheaply (fixed-axis fit, no tilt search), refine the best two
            pre = [_outline_score(fit_cylinder(sp, axis=a0), rays, sp, cfg, tol) for a0 in cands]
            keep = sorted(np.argsort(pre)[::-1][:2].tolist())
            cands = [cands[i] for i in keep]
        best = None
        for i, a0 in enumerate(cands):
            b, score = _refine_band(sp, a0, rays, cfg, tol, taper, trusted=disc_axis is not None and i == 0)
            if disc_axis is not None and i > 0:
                score = score / 1.2  # the disc normal wins unless the outline clearly disagrees
            if best is None or score > best[1]:
                best = (b, score)
        band = best[0] if step == 1 else fit_cylinder(pts, axis=best[0].axis, taper=taper)
        axis = band.axis
        # orient the axis out of the disc face (towards the disc surface region) when known
        ref = disc_axis
        if ref is None and run.masks[SURFACE].any():
            sp = back_project(run.depth, run.masks[SURFACE], run.intr)
            ref = sp.mean(0) - cen if len(sp) else None
        if ref is not None and np.dot(axis, ref) < 0:
            band = replace(band, axis=-band.axis, slope=-band.slope)
            axis = band.axis
    if cfg.boundary == "contour" and band is not None:
        bnd = _band_outline(band, rays, pts, tol)
    else:
        ring = inl & ~cv2.erode(inl.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        bnd = back_project(run.depth, ring, run.intr)
    def thickness_on(band, bnd):
        return measure_thickness(
            bnd, band, method=cfg.thickness_method, sector_deg=cfg.sector_deg, limb_margin_deg=cfg.limb_margin_deg,
            quantile=cfg.thickness_quantile, curve_tol_mm=tol, band_points=pts,
        )

    if band is None or cfg.thickness_method == "extent":
        t = pts @ axis
        thick = float(np.percentile(t, 99) - np.percentile(t, 1))
        n_sec, curve_pts = 0, (-1, -1)
    else:
        res = thickness_on(band, bnd)
        thick, n_sec, curve_pts = res.thickness_mm, res.n_sectors, (res.n_upper, res.n_lower)
    diameter = _side_diameter(run, pts, bnd, band, axis)
    if (source == "disc" and band is not None and rays is not None and cfg.thickness_method != "extent"
            and np.isfinite(diameter) and diameter > 0):
        if 2.0 * band.radius_mm / diameter > cfg.band_radius_refit_ratio:
            # a short or noisy band can fit far too flat (too large a radius), which skews where the
            # outline rays meet it; the silhouette width (independent of the fit) gives another
            # radius. Petals hiding the flanks narrow the silhouette too, so neither radius is
            # trusted blindly: the one whose outline curves are the more planar is kept.
            alt = fit_cylinder(pts, axis=band.axis, radius_mm=0.5 * diameter)
            alt_bnd = _band_outline(alt, rays, pts, tol)
            if _outline_score(alt, rays, pts, cfg, tol, alt_bnd) > _outline_score(band, rays, pts, cfg, tol, bnd):
                run.flag("band_radius_from_silhouette")
                band, bnd = alt, alt_bnd
                res = thickness_on(band, bnd)
                thick, curve_pts = res.thickness_mm, (res.n_upper, res.n_lower)
    if source == "band" and band is not None and np.isfinite(diameter) and diameter > 0:
        # two independent radii (curvature of the band, silhouette angle) agree only when the
        # axis found from the band alone is right
        ratio = 2.0 * band.radius_mm / diameter
        lo, hi = cfg.band_radius_consistency
        if not lo <= ratio <= hi:
            run.flag("band_axis_inconsistent")
            raise MeasurementError(
                f"head axis from the band alone is unreliable: band radius {band.radius_mm:.1f} mm disagrees "
                f"with the silhouette width {diameter:.1f} mm (ratio {ratio:.2f}, expected {lo:g}-{hi:g})"
            )
    if withhold:
        run.flag("thickness_withheld_few_band_points")
        thick = float("nan")
    elif -1 < min(curve_pts) < cfg.min_curve_points:
        # one boundary curve is hidden along the whole visible band: its plane is a guess
        run.flag("thickness_withheld_boundary_hidden")
        thick = float("nan")
    cam, hor = disc_tilt(axis)
    _plausibility(run, diameter, thick)
    return dict(
        diameter_mm=diameter,
        thickness_mm=thick,
        tilt_camera_deg=cam,
        tilt_horizontal_deg=hor,
        axis_source=source,
        radius_mm=float(band.radius_mm) if band is not None else float("nan"),
        n_sectors=n_sec,
    )


def _side_axis_candidates(pts: np.ndarray) -> list[np.ndarray]:
    """Axis directions perpendicular to the band's lateral direction, in and +-20 deg out of the
    image plane (a side view looks roughly perpendicular to the head axis)."""
    _, _, v, w = band_frame(pts)
    return [np.cos(p) * w + np.sin(p) * v for p in np.radians([0.0, 20.0, -20.0])]


def _band_outline(band, rays: np.ndarray, pts: np.ndarray, tol: float) -> np.ndarray:
    """The band outline on the band surface: rays that hit it, within eight pixels (plus half their extent) of
    the band's measured points along the axis (silhouette rays and far hits carry no position)."""
    bnd, hit = band.intersect_rays(rays)
    tp = band.axial(pts)
    lo, hi = quantile(tp, [0.005, 0.995])
    margin = 8 * tol + 0.5 * (hi - lo)
    tb = band.axial(bnd)
    return bnd[hit & (tb > lo - margin) & (tb < hi + margin)]


def _outline_score(band, rays, pts, cfg: MeasureConfig, tol: float, bnd: np.ndarray | None = None) -> int:
    """How planar the band outline's two boundary curves are around this band's axis (``bnd``:
    the outline :func:`_band_outline` gives for this band, when already computed)."""
    if bnd is None:
        bnd = _band_outline(band, rays, pts, tol)
    theta_max = visible_theta_max(band, limb_margin_deg=cfg.limb_margin_deg, sector_deg=cfg.sector_deg)
    try:
        return fit_band_planes(bnd, band.point, band.axis, theta_max=theta_max, sector_deg=cfg.sector_deg,
                               tol_mm=tol, tilt=False).support
    except MeasurementError:
        return 0


def _refine_band(pts, axis0, rays, cfg: MeasureConfig, tol: float, taper: bool, trusted: bool = False):
    """Band surface with the axis corrected until the band outline's boundary curves are planar.

    Returns the best band surface seen and its score (:func:`_outline_score`)."""
    band = fit_cylinder(pts, axis=axis0, taper=taper)
    if rays is None or cfg.axis_refine_iters == 0:
        return band, 0
    bnd = _band_outline(band, rays, pts, tol)
    best, best_score = band, _outline_score(band, rays, pts, cfg, tol, bnd)
    if trusted and best_score < cfg.min_outline_points:
        return best, best_score  # too little outline to correct a trusted (disc) axis with
    for _ in range(cfg.axis_refine_iters):
        theta_max = visible_theta_max(band, limb_margin_deg=cfg.limb_margin_deg, sector_deg=cfg.sector_deg)
        try:
            planes = fit_band_planes(bnd, band.point, band.axis, theta_max=theta_max, sector_deg=cfg.sector_deg,
                                     tol_mm=tol)
        except MeasurementError:
            break
        turn = np.degrees(np.arccos(np.clip(abs(float(planes.axis @ band.axis)), 0.0, 1.0)))
        if turn < 0.05 or turn > 25.0:
            break
        band = fit_cylinder(pts, axis=planes.axis, taper=taper)
        bnd = _band_outline(band, rays, pts, tol)
        score = _outline_score(band, rays, pts, cfg, tol, bnd)
        if score > best_score:
            best, best_score = band, score
    return best, best_score


def _silhouette_diameter(run: _Run, pts: np.ndarray, axis: np.ndarray) -> float:
    """Band width from its silhouette angle and its nearest depth, independent of curvature fits.

    Seen along the head axis, the band's silhouette rays are tangent to a circle of radius R whose
    centre lies at distance D = F + R from the camera, F being the distance of the band's nearest
    point; with the silhouette half-angle alpha, sin(alpha) = R / D gives
    R = F sin(alpha) / (1 - sin(alpha)). Only the axis direction enters.
    """
    a = axis / np.linalg.norm(axis)
    uv = run.boundary(run.masks[EDGE], EDGE)
    if run.cfg.silhouette_with_disc and run.masks[SURFACE].any():
        # the disc surface ends at the same rim: its outline widens the silhouette where petals
        # hide the band's flanks
        uv = np.concatenate([uv, run.boundary(run.masks[SURFACE], SURFACE)])
    rays = pixel_rays(uv, run.intr)
    rp = rays - np.outer(rays @ a, a)
    pp = pts - np.outer(pts @ a, a)
    cdir = pp.mean(0)
    cdir /= np.linalg.norm(cdir)
    lat = cross3(a, cdir)
    beta = np.arctan2(rp @ lat, rp @ cdir)
    if len(beta) < 6:
        return float("nan")
    alpha = 0.5 * float(beta.max() - beta.min())
    f = quantile(np.linalg.norm(pp, axis=1), 0.01)
    sa = np.sin(min(alpha, np.radians(80.0)))
    return float(2.0 * f * sa / (1.0 - sa))


def _side_diameter(run: _Run, pts, bnd, band, axis) -> float:
    method = run.cfg.side_diameter_method
    if band is None or method == "extent":
        return hull_diameter(plane_coordinates(pts, axis))
    if method == "radius":
        if len(bnd) == 0:
            raise MeasurementError("side diameter from the band radius: no band outline point lies on the band")
        t = band.axial(bnd)
        return float(2.0 * band.radius_at(np.percentile(t, 95)))
    if method == "silhouette":
        return _silhouette_diameter(run, pts, band.axis)
    # limbs: the silhouette tangent lines around the axis; the distance of a silhouette ray from
    # the axis line is the band's radius there, independent of the depth noise of the fit
    uv = run.boundary(run.masks[EDGE], EDGE)
    rays = pixel_rays(uv, run.intr)
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    bnd, _ = band.intersect_rays(rays)
    a = band.axis
    c = band.point
    nrm = np.cross(rays, a)
    nn = np.linalg.norm(nrm, axis=1)
    ok = nn > 1e-6
    dist = np.abs(c @ nrm[ok].T) / nn[ok]  # line-line distance (camera origin on every ray)
    _, theta, _, _ = cylindrical_coordinates(bnd[ok], c, a)
    side = np.sign(theta)
    r_sides = []
    for s in (-1.0, 1.0):
        d = dist[side == s]
        if len(d) < 3:
            return float(2.0 * band.radius_mm)
        r_sides.append(quantile(d, 0.98))
    return float(sum(r_sides))


def measure_view(
    capture,
    masks: np.ndarray,
    *,
    view: str,
    config: MeasureConfig | None = None,
    polygons=None,
) -> ViewMeasurement:
    """Measure one capture: disc diameter (front) or rim thickness and diameter (side).

    Parameters
    ----------
    capture : sunkit.io.Capture
        Colour, uint16 depth and intrinsics (depth_scale converts to mm).
    masks : (C, H, W) bool, C >= 2
        Class 0 disc_surface, class 1 disc_edge (either may be empty), e.g. from
        ``sunkit.io.rasterize_labels``.
    view : {"front", "side"}, keyword-only
    config : MeasureConfig or None, keyword-only
        Parameters (None = defaults).
    polygons : dict or list or None, keyword-only
        Optional sub-pixel outlines: ``{cls: [(K, 2) normalised polygon, ...]}`` or the list of
        ``LabelInstance`` the masks were rasterised from. When given, region boundaries come from
        them instead of the masks' pixel cracks (masks still select the depth pixels).

    Returns
    -------
    ViewMeasurement
        ``status="ok"`` with the numbers, or ``status="failed"`` with ``error`` saying why (no
        exception for measurement failures). ``flags`` lists quality warnings either way.

    Raises
    ------
    ValidationError
        ``view`` is not front/side, or ``masks`` does not have shape (C >= 2, H, W) of the capture.
    """
    if view not in ("front", "side"):
        raise ValidationError(f"measure_view: view must be 'front' or 'side', got {view!r}")
    cfg = config if config is not None else MeasureConfig()
    m = np.asarray(masks)
    h, w = capture.depth.shape
    if m.ndim != 3 or m.shape[0] < 2 or m.shape[1:] != (h, w):
        raise ValidationError(
            f"measure_view: masks must have shape (2, {h}, {w}) (class 0 disc_surface, 1 disc_edge), got {m.shape}"
        )
    m = m.astype(bool)
    pid = "" if capture.plant_id is None else str(capture.plant_id)
    # fragments are labelled in the window around every mask pixel, not the whole image
    y0, y1, x0, x1 = _roi(m, 1)
    win, polygons, n_stray = drop_stray_fragments(
        m[:, y0:y1, x0:x1], capture.depth[y0:y1, x0:x1], capture.intrinsics.fx, polygons,
        mm_per_unit=capture.intrinsics.mm_per_unit, margin=cfg.stray_margin, image_size=(w, h), origin=(x0, y0),
    )
    if n_stray:
        m = m.copy()
        m[:, y0:y1, x0:x1] = win
    run = _Run(capture, m, view, cfg, polygons)
    if n_stray:
        run.flag("stray_fragments_dropped")
    common = dict(plant_id=pid, view=view, method=_method(cfg, view), params=cfg.to_dict())
    try:
        out = _measure_front(run) if view == "front" else _measure_side(run)
    except MeasurementError as e:
        log.info("%s/%s failed: %s", pid, view, e)
        return ViewMeasurement(
            status="failed", error=str(e), flags=";".join(run.flags), n_points=run.n_points,
            fill_fraction=run.fill_fraction, **common,
        )
    except np.linalg.LinAlgError as e:
        return ViewMeasurement(
            status="failed", error=f"numerical failure in a fit: {e}", flags=";".join(run.flags),
            n_points=run.n_points, fill_fraction=run.fill_fraction, **common,
        )
    out.pop("n_sectors", None)
    return ViewMeasurement(
        n_points=run.n_points, flags=";".join(run.flags), fill_fraction=run.fill_fraction, **out, **common
    )
