"""The side-view chain: rim band depth -> head axis, rim thickness and diameter.

::

    interior band depth -> starting head axis (the disc-surface normal of this view when enough
    disc is visible, else a coarse search of the band's cylinder axis, screened on the outline)
    -> band cone (cylinder with taper) with that axis -> band outline intersected with the cone
    -> axis corrected until the outline's two boundary curves are planar (Hough-like tilt search)
    -> thickness = distance between the two envelope planes of the outline (occlusion only ever
       shortens the band) -> diameter from the silhouette angle and the band's nearest depth
    -> the uncertainty budgets of both (sunkit.measure.uncertainty) and the fitted geometry

All lengths are millimetres in the camera frame (x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from sunkit.cloud.cylinder import Cylinder, band_frame, fit_cylinder, search_band_axis
from sunkit.cloud.fastnp import cross3, quantile
from sunkit.cloud.height_surface import fit_height_surface
from sunkit.cloud.pose import standardize_pose
from sunkit.cloud.project import back_project, pixel_rays, valid_depth
from sunkit.errors import MeasurementError
from sunkit.measure.config import MeasureConfig
from sunkit.measure.diameter import hull_diameter, plane_coordinates
from sunkit.measure.outline import outline_occlusion_points
from sunkit.measure.results import ThicknessResult
from sunkit.measure.side_geometry import band_outline_rays, side_geometry
from sunkit.measure.thickness import (
    cylindrical_coordinates,
    fit_band_planes,
    measure_thickness,
    visible_theta_max,
)
from sunkit.measure.tilt import disc_tilt
from sunkit.measure.uncertainty import side_diameter_budget, side_thickness_budget
from sunkit.measure.window import EDGE, SURFACE, ViewWindow

__all__ = ["measure_side"]


def measure_side(run: ViewWindow) -> dict:
    """Measure the rim band of a side view: head axis, rim thickness and diameter.

    Parameters
    ----------
    run : ViewWindow
        The view's window; its flags, ``n_points`` and ``fill_fraction`` are set on the way.

    Returns
    -------
    dict
        ``diameter_mm``, ``thickness_mm`` (mm; thickness NaN when withheld), ``tilt_camera_deg``,
        ``tilt_horizontal_deg`` (degrees), ``axis_source`` (``disc``, ``band`` or ``pca``),
        ``radius_mm`` (the band surface's radius, NaN without one), ``diameter_u_mm`` and
        ``thickness_u_mm`` (standard uncertainties, mm), ``geometry`` (the fitted band, its planes,
        outline and axis, :class:`sunkit.measure.geometry.MeasuredGeometry`) and ``n_sectors``
        (thickness sectors used; not a field of :class:`sunkit.measure.ViewMeasurement`) and
        ``outline_hidden_fraction`` (the share of the band outline a nearer surface hides).

    Raises
    ------
    MeasurementError
        No band visible, too few depth points, no trustworthy axis, a failed fit or an
        implausible size.
    """
    cfg = run.cfg
    pts, inl = _band_points(run)
    cen = pts.mean(0)
    px_mm = float(np.linalg.norm(cen)) / run.intr.fx  # one pixel at the band's distance
    tol = max(px_mm, 0.2)
    if cfg.axis == "pca":
        band, rays, withhold = None, None, False
        axis, source = standardize_pose(pts).normal, "pca"
    else:
        band, rays, source, withhold = _search_band(run, pts, cen, tol)
        axis = band.axis
    drop = None
    if cfg.exclude_hidden_band_outline and band is not None and rays is not None:
        drop = _hidden_band_rays(run, band, rays, pts, tol)
    if cfg.boundary == "contour" and band is not None:
        bnd = _band_outline(band, rays, pts, tol, drop)
    else:
        bnd = run.outer_ring_points(inl)
    res = None
    if band is None or cfg.thickness_method == "extent":
        t = pts @ axis
        thick = float(np.percentile(t, 99) - np.percentile(t, 1))
        n_sec, curve_pts = 0, (-1, -1)
    else:
        res = _band_thickness(run, band, bnd, pts, tol)
        thick, n_sec, curve_pts = res.thickness_mm, res.n_sectors, (res.n_upper, res.n_lower)
    diameter = _side_diameter(run, pts, bnd, band, axis)
    if (source == "disc" and band is not None and rays is not None and cfg.thickness_method != "extent"
            and np.isfinite(diameter) and diameter > 0):
        refit = _refit_flat_band(run, band, bnd, rays, pts, tol, diameter, drop)
        if refit is not None:
            band, bnd = refit
            res = _band_thickness(run, band, bnd, pts, tol)
            thick, curve_pts = res.thickness_mm, (res.n_upper, res.n_lower)
    if source == "band" and band is not None and np.isfinite(diameter) and diameter > 0:
        _check_band_axis(run, band, diameter)
    thick = _withhold_thickness(run, thick, withhold, curve_pts)
    cam, hor = disc_tilt(axis)
    run.check_plausible(diameter, thick)
    budgets = _side_budgets(run, pts, band, axis, res, thick, diameter, source)
    geometry = side_geometry(run, pts, bnd, band, axis, res, tol, rays is not None, budgets)
    return dict(
        diameter_mm=diameter,
        thickness_mm=thick,
        diameter_u_mm=budgets["diameter"]["u_mm"] if np.isfinite(diameter) else float("nan"),
        thickness_u_mm=budgets["thickness"]["u_mm"] if np.isfinite(thick) else float("nan"),
        tilt_camera_deg=cam,
        tilt_horizontal_deg=hor,
        axis_source=source,
        radius_mm=float(band.radius_mm) if band is not None else float("nan"),
        n_sectors=n_sec,
        outline_hidden_fraction=geometry.outline_hidden_fraction,
        geometry=geometry,
    )


def _side_budgets(run: ViewWindow, pts: np.ndarray, band: Cylinder | None, axis: np.ndarray,
                  res: ThicknessResult | None, thick: float, diameter: float, source: str) -> dict:
    """The uncertainty budgets of the side view's thickness and diameter (:mod:`sunkit.measure.uncertainty`)."""
    cfg = run.cfg
    a = axis / np.linalg.norm(axis)
    cen = pts.mean(0)
    noise = float(band.scale_mm) if band is not None else float("nan")
    budgets = {}
    if np.isfinite(thick):
        planes = res is not None and res.method == "planes"
        budgets["thickness"] = side_thickness_budget(
            thickness_mm=thick, axis=a, centre_mm=cen, fx_px=run.intr.fx, band_noise_mm=noise, n_points=len(pts),
            rms_front_mm=res.rms_upper_mm if planes else float("nan"), n_front=res.n_upper if planes else 0,
            rms_back_mm=res.rms_lower_mm if planes else float("nan"), n_back=res.n_lower if planes else 0,
            axis_from_band=source == "band", config=cfg,
        )
    if np.isfinite(diameter):
        nearest = quantile(np.linalg.norm(pts - np.outer(pts @ a, a), axis=1), 0.01)
        budgets["diameter"] = side_diameter_budget(
            diameter_mm=diameter, centre_mm=cen, fx_px=run.intr.fx, nearest_mm=float(nearest), band_noise_mm=noise,
            config=cfg,
        )
    return budgets


def _band_points(run: ViewWindow) -> tuple[np.ndarray, np.ndarray]:
    """Interior depth points (mm) of the disc-edge band and their pixels; fails without a band."""
    E = run.masks[EDGE]
    if not E.any():
        run.flag("no_edge_visible")
        raise MeasurementError("no disc_edge pixels in the side view: the rim band is not visible")
    run.check_region(EDGE)
    pts, inl = run.interior_points(E, "disc_edge")
    run.n_points = len(pts)
    return pts, inl


def _search_band(
    run: ViewWindow, pts: np.ndarray, cen: np.ndarray, tol: float
) -> tuple[Cylinder, np.ndarray | None, str, bool]:
    """The band surface of the best head axis, oriented out of the disc face when known.

    Returns the band, the outline's pixel rays (None without a contour boundary), the axis source
    (``disc`` or ``band``) and whether the thickness is to be withheld (too few band points to find
    the axis from the band alone: the silhouette diameter is still reported).
    """
    cfg = run.cfg
    taper = cfg.band_model == "cone"
    withhold = False
    disc_axis = _disc_axis(run, cen) if cfg.axis in ("auto", "disc") else None
    if disc_axis is None and cfg.axis == "disc":
        raise MeasurementError("axis='disc' but too little disc surface is visible in the side view")
    source = "disc" if disc_axis is not None else "band"
    if source == "band":
        run.flag("axis_from_band")
        withhold = len(pts) < cfg.min_band_points_axis
    # the axis search fits the band surface many times: an even subset of the points suffices
    # there, and the band of the chosen axis is refitted to all of them below
    step = -(-len(pts) // cfg.axis_search_points) if cfg.axis_search_points else 1
    sp = pts[::step]
    cands = _axis_candidates(pts, disc_axis, cfg, taper)
    uv = run.boundary(run.masks[EDGE], EDGE) if cfg.boundary == "contour" else None
    rays = pixel_rays(uv, run.intr) if uv is not None else None
    if rays is not None and len(cands) > 2:
        # screen the starting axes cheaply (fixed-axis fit, no tilt search), refine the best two
        pre = [_outline_score(fit_cylinder(sp, axis=a0), rays, sp, cfg, tol) for a0 in cands]
        keep = sorted(np.argsort(pre)[::-1][:2].tolist())
        cands = [cands[i] for i in keep]
    best = _best_band(cands, sp, rays, cfg, tol, taper, disc_first=disc_axis is not None)
    band = best if step == 1 else fit_cylinder(pts, axis=best.axis, taper=taper)
    return _orient_band(run, band, disc_axis, cen), rays, source, withhold


def _axis_candidates(pts: np.ndarray, disc_axis: np.ndarray | None, cfg: MeasureConfig, taper: bool) -> list:
    """Starting head axes: the disc normal when known, else the band's own axis (and, with the tilt
    search on, the directions of :func:`_side_axis_candidates`)."""
    cands = [disc_axis] if disc_axis is not None else []
    if disc_axis is None:
        cands.append(fit_cylinder(pts, taper=taper).axis if cfg.axis_refine_iters == 0 else search_band_axis(pts))
        if cfg.axis_refine_iters > 0:
            cands += _side_axis_candidates(pts)
    return cands


def _best_band(cands: list, sp: np.ndarray, rays, cfg: MeasureConfig, tol: float, taper: bool,
               disc_first: bool) -> Cylinder:
    """The refined band (:func:`_refine_band`) of the starting axis whose outline is the most planar;
    with ``disc_first`` the first candidate is the disc normal, which wins unless the outline clearly
    disagrees."""
    best = None
    for i, a0 in enumerate(cands):
        b, score = _refine_band(sp, a0, rays, cfg, tol, taper, trusted=disc_first and i == 0)
        if disc_first and i > 0:
            score = score / 1.2  # the disc normal wins unless the outline clearly disagrees
        if best is None or score > best[1]:
            best = (b, score)
    return best[0]


def _orient_band(run: ViewWindow, band: Cylinder, disc_axis: np.ndarray | None, cen: np.ndarray) -> Cylinder:
    """The band with its axis pointing out of the disc face (towards the disc surface region) when known."""
    ref = disc_axis
    if ref is None and run.masks[SURFACE].any():
        sp = back_project(run.depth, run.masks[SURFACE], run.intr)
        ref = sp.mean(0) - cen if len(sp) else None
    if ref is not None and np.dot(band.axis, ref) < 0:
        band = replace(band, axis=-band.axis, slope=-band.slope)
    return band


def _band_thickness(run: ViewWindow, band: Cylinder, bnd: np.ndarray, pts: np.ndarray, tol: float) -> ThicknessResult:
    """Rim thickness of the band outline ``bnd`` around ``band``'s axis (``MeasureConfig`` settings)."""
    cfg = run.cfg
    return measure_thickness(
        bnd, band, method=cfg.thickness_method, sector_deg=cfg.sector_deg, limb_margin_deg=cfg.limb_margin_deg,
        quantile=cfg.thickness_quantile, curve_tol_mm=tol, band_points=pts, envelope_q=cfg.envelope_q,
    )


def _refit_flat_band(run: ViewWindow, band: Cylinder, bnd: np.ndarray, rays: np.ndarray, pts: np.ndarray,
                     tol: float, diameter: float, drop: np.ndarray | None = None) -> tuple[Cylinder, np.ndarray] | None:
    """A band with the silhouette radius, and its outline, when it replaces a band fitted too flat.

    A short or noisy band can fit far too flat (too large a radius), which skews where the outline
    rays meet it; the silhouette width (independent of the fit) gives another radius. Petals hiding
    the flanks narrow the silhouette too, so neither radius is trusted blindly: the one whose
    outline curves are the more planar is kept (flag ``band_radius_from_silhouette``). None keeps
    ``band``.
    """
    cfg = run.cfg
    if not 2.0 * band.radius_mm / diameter > cfg.band_radius_refit_ratio:
        return None
    alt = fit_cylinder(pts, axis=band.axis, radius_mm=0.5 * diameter)
    alt_bnd = _band_outline(alt, rays, pts, tol, drop)
    if _outline_score(alt, rays, pts, cfg, tol, alt_bnd) > _outline_score(band, rays, pts, cfg, tol, bnd):
        run.flag("band_radius_from_silhouette")
        return alt, alt_bnd
    return None


def _check_band_axis(run: ViewWindow, band: Cylinder, diameter: float) -> None:
    """Fail a head axis found from the band alone when the band's two independent radii (curvature of
    the band, silhouette angle) disagree: they agree only when that axis is right."""
    ratio = 2.0 * band.radius_mm / diameter
    lo, hi = run.cfg.band_radius_consistency
    if not lo <= ratio <= hi:
        run.flag("band_axis_inconsistent")
        raise MeasurementError(
            f"head axis from the band alone is unreliable: band radius {band.radius_mm:.1f} mm disagrees "
            f"with the silhouette width {diameter:.1f} mm (ratio {ratio:.2f}, expected {lo:g}-{hi:g})"
        )


def _withhold_thickness(run: ViewWindow, thick: float, few_band_points: bool, curve_pts: tuple[int, int]) -> float:
    """NaN (flagged) for a thickness that cannot be trusted, else ``thick``."""
    if few_band_points:
        run.flag("thickness_withheld_few_band_points")
        return float("nan")
    if -1 < min(curve_pts) < run.cfg.min_curve_points:
        # one boundary curve is hidden along the whole visible band: its plane is a guess
        run.flag("thickness_withheld_boundary_hidden")
        return float("nan")
    return thick


def _disc_axis(run: ViewWindow, band_centroid: np.ndarray) -> np.ndarray | None:
    """Disc-surface normal of this (side) view, oriented out of the disc face; None if too little."""
    cfg = run.cfg
    S = run.masks[SURFACE]
    if not S.any():
        return None
    inl = run.inlier_pixels(S)
    need = cfg.min_disc_points_axis if cfg.axis == "auto" else cfg.min_points
    if int(inl.sum()) < need and cfg.disc_axis_sparse:
        inl = _sparse_disc_pixels(run, S)
        if int(inl.sum()) >= need:
            run.flag("disc_axis_sparse")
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


def _sparse_disc_pixels(run: ViewWindow, mask: np.ndarray) -> np.ndarray:
    """(h, w) bool: every pixel with depth in ``mask`` eroded by ``erode_px`` (no neighbourhood test).

    Seen at grazing incidence, as in most side views, the disc face returns depth on scattered
    pixels only, and :meth:`ViewWindow.inlier_pixels` (whose test needs a fully valid window)
    keeps none of them; the robust plane fit copes with the flying pixels this lets in, and depth
    noise along rays that graze a plane barely tilts it.
    """
    core = mask
    if run.cfg.erode_px > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
        core = cv2.erode(mask.astype(np.uint8), kernel, iterations=int(run.cfg.erode_px)).astype(bool)
    return core & valid_depth(run.depth)


def _side_axis_candidates(pts: np.ndarray) -> list[np.ndarray]:
    """Axis directions perpendicular to the band's lateral direction, in and +-20 deg out of the
    image plane (a side view looks roughly perpendicular to the head axis)."""
    _, _, v, w = band_frame(pts)
    return [np.cos(p) * w + np.sin(p) * v for p in np.radians([0.0, 20.0, -20.0])]


def _band_outline(band, rays: np.ndarray, pts: np.ndarray, tol: float, drop: np.ndarray | None = None) -> np.ndarray:
    """The band outline on the band surface: rays that hit it, within eight pixels (plus half their extent) of
    the band's measured points along the axis (silhouette rays and far hits carry no position); without
    the rays flagged in ``drop`` (:func:`_hidden_band_rays`) while six or more are left."""
    bnd, keep = band_outline_rays(band, rays, pts, tol)
    if drop is not None and np.count_nonzero(keep & ~drop) >= 6:
        keep = keep & ~drop
    return bnd[keep]


def _hidden_band_rays(run: ViewWindow, band: Cylinder, rays: np.ndarray, pts: np.ndarray, tol: float) -> np.ndarray:
    """(K,) bool over the band outline's rays: those where a nearer surface (a leaf, a neighbour's
    petals) borders the band, so that the outline there is the occluder's edge, not the band's
    (``MeasureConfig.exclude_hidden_band_outline``; flag ``band_outline_hidden_dropped`` when any).
    The head's own disc surface is not an occluder."""
    uv = run.boundary(run.masks[EDGE], EDGE)
    on_band, keep = band_outline_rays(band, rays, pts, tol)
    hidden = np.zeros(len(uv), dtype=bool)
    if keep.any():
        hid, _ = outline_occlusion_points(run.depth, run.masks[EDGE], uv[keep], on_band[keep, 2],
                                          margin_mm=run.cfg.occluder_margin_mm, skip=run.masks[SURFACE])
        hidden[np.flatnonzero(keep)] = hid
    if hidden.any():
        run.flag("band_outline_hidden_dropped")
    return hidden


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


def _silhouette_diameter(run: ViewWindow, pts: np.ndarray, axis: np.ndarray) -> float:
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


def _side_diameter(run: ViewWindow, pts, bnd, band, axis) -> float:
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
