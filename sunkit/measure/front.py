"""The front-view chain: disc surface depth -> disc diameter and tilt.

::

    interior depth (eroded mask, organised pixel-neighbourhood outlier test)
    -> robust quadric disc surface (IRLS, Tukey) -> fill + PCA pose of the completed disc
    -> sub-pixel mask boundary (pixel cracks, or label polygons) intersected with the surface
    -> ellipse fitted to the outer envelope (petal dents ignored); hull and circle beside it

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
from sunkit.measure.outline import outline_occlusion
from sunkit.measure.tilt import disc_tilt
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
        ``diameter_mm``, ``hull_diameter_mm``, ``circle_diameter_mm``, ``ellipse_major_mm``,
        ``ellipse_minor_mm`` (mm), ``tilt_camera_deg``, ``tilt_horizontal_deg`` (degrees) and
        ``axis_source="disc"``: fields of :class:`sunkit.measure.ViewMeasurement`.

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
    if cfg.boundary == "contour":
        uv = run.boundary(S, SURFACE)
        bnd, hit = surf.intersect_rays(pixel_rays(uv, run.intr))
        bnd = bnd[hit]
        hidden, _ = outline_occlusion(run.depth, S, uv[hit], bnd[:, 2], margin_mm=cfg.occluder_margin_mm)
        if hidden >= cfg.max_hidden_outline:
            run.flag("outline_occluded")
    else:  # plain: the outermost measured points
        bnd = run.outer_ring_points(inl)
    px_mm = float(np.median(pts[:, 2])) / run.intr.fx  # one pixel at the disc's distance
    res = measure_diameter(
        bnd, normal=normal, method=cfg.diameter_method, inner_k=cfg.ellipse_inner_k,
        envelope_tol_mm=cfg.envelope_tol_px * px_mm,
    )
    cam, hor = disc_tilt(surf.mean_normal())
    run.check_plausible(res.diameter_mm, float("nan"))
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
