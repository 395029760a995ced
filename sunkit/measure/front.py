"""The front-view chain: disc surface depth -> disc diameter and tilt.

::

    interior depth (eroded mask, organised pixel-neighbourhood outlier test)
    -> robust quadric disc surface (IRLS, Tukey) -> fill + PCA pose of the completed disc
    -> sub-pixel mask boundary (pixel cracks, or label polygons) intersected with the surface
    -> ellipse fitted to the outer envelope (petal dents ignored); hull and circle beside it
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
from sunkit.measure.outline import outline_occlusion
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
        ``tilt_horizontal_deg`` (degrees), ``axis_source="disc"`` and ``geometry`` (the fitted
        outline, ellipse, circle and axis, :class:`sunkit.measure.geometry.MeasuredGeometry`):
        fields of :class:`sunkit.measure.ViewMeasurement`.

    Raises
    ------
    MeasurementError
        No disc surface, too few depth points, a failed fit or an implausible diameter.
    """
    cfg = run.cfg
    S = run.masks[SURFACE]
    if not S.any():
        raise MeasurementError("the disc_surface mask is empty (0 px): no disc surface to measure")
    run.check_region(SURFACE)
    pts, inl = run.interior_points(S, "disc_surface")
    run.n_points = len(pts)
    surf = fit_height_surface(pts, degree=2 if cfg.surface == "quadric" else 1, iters=cfg.robust_iters)
    cloud, _ = fill(S, run.intr, surf, depth_mm=run.depth, inliers=inl)
    pose = standardize_pose(cloud)
    normal = pose.normal
    hidden = unknown = float("nan")
    if cfg.boundary == "contour":
        uv = run.boundary(S, SURFACE)
        bnd, hit = surf.intersect_rays(pixel_rays(uv, run.intr))
        bnd = bnd[hit]
        hidden, unknown = outline_occlusion(run.depth, S, uv[hit], bnd[:, 2], margin_mm=cfg.occluder_margin_mm)
        if hidden >= cfg.max_hidden_outline:
            run.flag("outline_occluded")
    else:  # plain: the outermost measured points
        bnd = run.outer_ring_points(inl)
    z_mm = float(np.median(pts[:, 2]))
    px_mm = z_mm / run.intr.fx  # one pixel at the disc's distance
    res = measure_diameter(
        bnd, normal=normal, method=cfg.diameter_method, inner_k=cfg.ellipse_inner_k,
        envelope_tol_mm=cfg.envelope_tol_px * px_mm,
    )
    cam, hor = disc_tilt(surf.mean_normal())
    run.check_plausible(res.diameter_mm, float("nan"))
    finite = np.all(np.isfinite(bnd), axis=1)
    on = np.zeros(len(bnd), dtype=bool)
    on[finite] = res.on_ellipse
    budget = front_diameter_budget(
        diameter_mm=res.diameter_mm, depth_mm=z_mm, fx_px=run.intr.fx, depth_noise_mm=surf.scale_mm,
        tilt_deg=cam, n_points=len(pts), fit_rms_mm=res.fit_rms_mm, n_fit=res.n_fit, config=cfg,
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
        geometry=geometry,
    )
