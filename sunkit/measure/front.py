"""The front-view chain: disc surface depth -> disc diameter and tilt.

::

    disc mask split by depth (a touching neighbour's head at another depth removed)
    -> interior depth (eroded mask, organised pixel-neighbourhood outlier test)
    -> robust quadric disc surface (IRLS, Tukey) -> fill + PCA pose of the completed disc
    -> sub-pixel mask boundary (pixel cracks, or label polygons) intersected with the surface
    -> outline points hidden by a nearer surface (a leaf, a neighbour's head) left out
    -> ellipse fitted to the outer envelope of the visible arc (petal dents ignored; a circle when
       too little is visible); hull and circle beside it
    -> the diameter's uncertainty budget (sunkit.measure.uncertainty) and the fitted geometry

All lengths are millimetres in the camera frame (x right, y down, z forward).
"""

from __future__ import annotations

import numpy as np

from sunkit.cloud.fill import fill
from sunkit.cloud.height_surface import fit_height_surface
from sunkit.cloud.pose import standardize_pose
from sunkit.cloud.project import pixel_rays
from sunkit.errors import MeasurementError
from sunkit.measure.diameter import measure_diameter
from sunkit.measure.geometry import MeasuredGeometry
from sunkit.measure.occlusion import depth_split, open_split_mask
from sunkit.measure.outline import outline_occlusion_points
from sunkit.measure.tilt import disc_tilt
from sunkit.measure.uncertainty import front_diameter_budget
from sunkit.measure.window import SURFACE, ViewWindow

__all__ = ["measure_front"]


def measure_front(run: ViewWindow) -> dict:
    """Measure the disc of a front view.

    Parameters
    ----------
    run : ViewWindow
        The view's window; its flags, ``n_points`` and ``fill_fraction`` are set on the way.

    Returns
    -------
    dict
        ``diameter_mm``, ``diameter_u_mm`` (its standard uncertainty), ``hull_diameter_mm``,
        ``circle_diameter_mm``, ``ellipse_major_mm``, ``ellipse_minor_mm`` (mm), ``tilt_camera_deg``,
        ``tilt_horizontal_deg`` (degrees), ``axis_source="disc"``, ``outline_hidden_fraction`` (the
        share of the outline hidden by a nearer surface), ``mask_split_fraction`` (the share of
        the mask removed by the depth split) and ``geometry`` (the fitted
        outline, ellipse, circle and axis, :class:`sunkit.measure.geometry.MeasuredGeometry`):
        fields of :class:`sunkit.measure.ViewMeasurement`.

    Raises
    ------
    MeasurementError
        No disc surface, too few depth points, too little of the outline visible
        (``MeasureConfig.min_visible_outline``; flag ``outline_mostly_hidden``), a failed fit or an
        implausible diameter.
    """
    cfg = run.cfg
    S = run.masks[SURFACE]
    if not S.any():
        raise MeasurementError("the disc_surface mask is empty (0 px): no disc surface to measure")
    run.check_region(SURFACE)
    split_share = 0.0
    if cfg.depth_split_margin_mm > 0:
        split = depth_split(run.depth, S, run.intr, margin_mm=cfg.depth_split_margin_mm,
                            jump_mm=cfg.depth_split_jump_mm, min_share=cfg.depth_split_min_share,
                            robust_iters=cfg.robust_iters, count_barriers=cfg.depth_split_count_barriers)
        if split is not None:
            # a touching neighbour at another depth: the disc is measured without it, its outline
            # from the split mask's pixel cracks (the label outline ran round both heads)
            S, split_share = open_split_mask(split.mask, cfg.depth_split_open_frac), split.removed_fraction
            run.replace_mask(SURFACE, S)
            run.flag("mask_depth_split")
    pts, inl = run.interior_points(S, "disc_surface")
    run.n_points = len(pts)
    surf = fit_height_surface(pts, degree=2 if cfg.surface == "quadric" else 1, iters=cfg.robust_iters,
                              frame_trim_k=cfg.surface_frame_trim_k)
    cloud, _ = fill(S, run.intr, surf, depth_mm=run.depth, inliers=inl)
    pose = standardize_pose(cloud)
    normal = pose.normal
    hidden = unknown = float("nan")
    visible = None
    if cfg.boundary == "contour":
        uv = run.boundary(S, SURFACE)
        bnd, hit = surf.intersect_rays(pixel_rays(uv, run.intr))
        bnd = bnd[hit]
        hid, unk = outline_occlusion_points(run.depth, S, uv[hit], bnd[:, 2], margin_mm=cfg.occluder_margin_mm)
        hidden = float(hid.mean()) if len(hid) else 0.0
        unknown = float(unk.mean()) if len(unk) else 0.0
        if hidden >= cfg.max_hidden_outline:
            run.flag("outline_occluded")
        if cfg.exclude_hidden_outline and hid.any():
            visible = ~hid
    else:  # plain: the outermost measured points
        bnd = run.outer_ring_points(inl)
    z_mm = float(np.median(pts[:, 2]))
    px_mm = z_mm / run.intr.fx  # one pixel at the disc's distance
    finite = np.all(np.isfinite(bnd), axis=1)
    # the consensus start only where the depth split cut the mask (MeasureConfig.ellipse_consensus_px)
    consensus = cfg.ellipse_consensus_px * px_mm if cfg.ellipse_consensus_px > 0 and split_share > 0 else None
    res = measure_diameter(
        bnd, normal=normal, method=cfg.diameter_method, inner_k=cfg.ellipse_inner_k,
        envelope_tol_mm=cfg.envelope_tol_px * px_mm, visible=visible,
        ellipse_min_visible=cfg.ellipse_min_visible,
        consensus_tol_mm=consensus,
    )
    arc = res.visible_arc if visible is not None else 1.0
    if arc < cfg.min_visible_outline:
        run.flag("outline_mostly_hidden")
        raise MeasurementError(
            f"only {100 * arc:.0f} % of the disc outline is visible (a nearer surface hides the rest); need at "
            f"least {100 * cfg.min_visible_outline:.0f} % (MeasureConfig.min_visible_outline) to fit it"
        )
    if res.circle_fallback:
        run.flag("outline_circle_fit")
    cam, hor = disc_tilt(surf.mean_normal())
    run.check_plausible(res.diameter_mm, float("nan"))
    on = np.zeros(len(bnd), dtype=bool)
    on[finite] = res.on_ellipse
    budget = front_diameter_budget(
        diameter_mm=res.diameter_mm, depth_mm=z_mm, fx_px=run.intr.fx, depth_noise_mm=surf.scale_mm,
        tilt_deg=cam, n_points=len(pts), fit_rms_mm=res.fit_rms_mm, n_fit=res.n_fit,
        hidden_fraction=1.0 - arc, config=cfg,
    )
    geometry = MeasuredGeometry(
        view="front", outline_mm=bnd[finite], on_model=on[finite], head_axis=normal, ellipse=res.ellipse,
        circle=res.circle, outline_hidden_fraction=hidden, outline_unknown_fraction=unknown,
        budgets={"diameter": budget},
    )
    return dict(
        diameter_mm=res.diameter_mm,
        diameter_u_mm=budget["u_mm"],
        hull_diameter_mm=res.hull_diameter_mm,
        circle_diameter_mm=res.circle_diameter_mm,
        ellipse_major_mm=res.ellipse_major_mm,
        ellipse_minor_mm=res.ellipse_minor_mm,
        tilt_camera_deg=cam,
        tilt_horizontal_deg=hor,
        axis_source="disc",
        outline_hidden_fraction=hidden,
        outline_visible_arc=arc if cfg.boundary == "contour" else float("nan"),
        mask_split_fraction=split_share,
        geometry=geometry,
    )
