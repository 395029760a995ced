"""The side view's fitted geometry: the band outline on the band surface, the band and its two planes.

:func:`band_outline_rays` places the band's outline on the fitted band surface (the side chain's
outline step); :func:`side_geometry` gathers what the side chain fitted into a
:class:`sunkit.measure.geometry.MeasuredGeometry`. Millimetres, camera frame (x right, y down,
z forward).
"""

from __future__ import annotations

import numpy as np

from sunkit.cloud.fastnp import quantile
from sunkit.cloud.project import pixel_rays
from sunkit.measure.geometry import BandSurface, MeasuredGeometry, Plane3D
from sunkit.measure.outline import outline_occlusion
from sunkit.measure.results import ThicknessResult
from sunkit.measure.window import EDGE, ViewWindow

__all__ = ["band_outline_rays", "side_geometry"]

_PLANE_BAND = 2.5  # half-width of a boundary plane's envelope, in pixels (fit_band_planes' k_in)


def band_outline_rays(band, rays: np.ndarray, pts: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Every outline ray's point on the band surface, and which of them form the band outline.

    Parameters
    ----------
    band : sunkit.cloud.Cylinder
        The band surface.
    rays : (K, 3) float
        The outline pixels' viewing rays (camera frame).
    pts : (N, 3) float
        The band's depth points, mm.
    tol : float
        About one pixel at the band's distance, mm.

    Returns
    -------
    points : (K, 3) float64
        Each ray's nearest point on the band surface (or its closest approach to the axis), mm.
    keep : (K,) bool
        Rays that hit the surface within eight pixels (plus half their extent) of the band's points
        along the axis: the band outline (silhouette rays and far hits carry no position).
    """
    bnd, hit = band.intersect_rays(rays)
    tp = band.axial(pts)
    lo, hi = quantile(tp, [0.005, 0.995])
    margin = 8 * tol + 0.5 * (hi - lo)
    tb = band.axial(bnd)
    return bnd, hit & (tb > lo - margin) & (tb < hi + margin)


def side_geometry(
    run: ViewWindow,
    pts: np.ndarray,
    bnd: np.ndarray,
    band,
    axis: np.ndarray,
    res: ThicknessResult | None,
    tol: float,
    contour: bool,
    budgets: dict,
) -> MeasuredGeometry:
    """What a side view fitted, as a :class:`~sunkit.measure.geometry.MeasuredGeometry`.

    Parameters
    ----------
    run : ViewWindow
        The view's window (depth and masks for the outline's occlusion test).
    pts : (N, 3) float
        The band's depth points, mm.
    bnd : (K, 3) float
        The band outline used, mm, camera frame.
    band : sunkit.cloud.Cylinder or None
        The final band surface (None for the plain PCA chain).
    axis : (3,) float
        The head axis.
    res : ThicknessResult or None
        The thickness fit (its planes when ``method == "planes"``).
    tol : float
        About one pixel at the band's distance, mm.
    contour : bool
        The outline came from the band's pixel outline (so its occlusion can be tested).
    budgets : dict
        The uncertainty budgets by trait.

    Returns
    -------
    MeasuredGeometry
        ``on_model`` marks the outline points within 2.5 pixels of either plane (all False without
        planes); the front plane is the one further along ``axis`` (the axis points out of the disc
        face when the disc surface is visible).
    """
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    bnd = np.asarray(bnd, dtype=np.float64).reshape(-1, 3)
    on = np.zeros(len(bnd), dtype=bool)
    front = back = surface = None
    hidden = unknown = float("nan")
    if band is not None:
        surface = BandSurface(np.asarray(band.point, dtype=np.float64), np.asarray(band.axis, dtype=np.float64),
                              float(band.radius_mm), float(band.slope), float(band.scale_mm))
        if res is not None and res.method == "planes" and np.isfinite(res.upper_mm):
            front = Plane3D(band.point + res.upper_mm * band.axis, np.asarray(band.axis, dtype=np.float64))
            back = Plane3D(band.point + res.lower_mm * band.axis, np.asarray(band.axis, dtype=np.float64))
            t = band.axial(bnd)
            w = _PLANE_BAND * tol
            on = (np.abs(t - res.upper_mm) < w) | (np.abs(t - res.lower_mm) < w)
        if contour:
            uv = run.boundary(run.masks[EDGE], EDGE)
            pts_all, keep = band_outline_rays(band, pixel_rays(uv, run.intr), pts, tol)
            if keep.any():
                hidden, unknown = outline_occlusion(run.depth, run.masks[EDGE], uv[keep], pts_all[keep, 2],
                                                    margin_mm=run.cfg.occluder_margin_mm)
    finite = np.all(np.isfinite(bnd), axis=1)
    return MeasuredGeometry(
        view="side", outline_mm=bnd[finite], on_model=on[finite], head_axis=a, band=surface, front_plane=front,
        back_plane=back, outline_hidden_fraction=hidden, outline_unknown_fraction=unknown, budgets=budgets,
    )
