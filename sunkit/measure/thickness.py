"""Rim thickness: the extent of the disc-edge band along the head axis.

The band's 2-D boundary, placed in 3-D on the fitted band surface, consists of two curves where the
band is unoccluded (the front curve at the disc margin, the back curve where the band meets the
back of the head) plus the outlines of whatever hides it (petals hanging over the margin, bracts
covering the lower rim). In cylindrical coordinates around the head axis (axial ``t``, azimuth
``theta``), each azimuth sector's thickness is the distance between its upper and lower boundary
curve. Occlusion can only shorten a sector, never lengthen it, so the rim thickness is an upper
quantile of the per-sector thicknesses over the sectors that face the camera (sectors close to the
silhouette, where the viewing ray grazes the band, are dropped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sunkit.cloud.fastnp import cross3, median, quantile_rows
from sunkit.cloud.fastnp import quantile as _quantile
from sunkit.errors import MeasurementError
from sunkit.measure.results import ThicknessResult

__all__ = ["measure_thickness", "visible_theta_max", "cylindrical_coordinates", "sector_thicknesses", "fit_band_planes", "BandPlanes"]


def cylindrical_coordinates(points: np.ndarray, point: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, ...]:
    """Axial coordinate, azimuth and radius of points around an axis line.

    The azimuth is zero in the direction from the axis towards the camera (origin) and grows
    towards ``axis x that direction``.

    Parameters
    ----------
    points : (N, 3) float
        Millimetres, camera frame.
    point : (3,) float
        A point on the axis, mm.
    axis : (3,) float
        Axis direction (unit).

    Returns
    -------
    t : (N,) float64
        Axial coordinate from ``point``, mm.
    theta : (N,) float64
        Azimuth, radians in (-pi, pi].
    rho : (N,) float64
        Distance from the axis, mm.
    camera_distance_mm : float
        Distance from the camera centre to the axis line.
    """
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    c = np.asarray(point, dtype=np.float64)
    v = -c - np.dot(-c, a) * a
    dcam = float(np.linalg.norm(v))
    u0 = v / dcam if dcam > 1e-9 else cross3(a, [1.0, 0.0, 0.0])
    u0 = u0 / np.linalg.norm(u0)
    lat = cross3(a, u0)
    q = np.asarray(points, dtype=np.float64) - c
    t = q @ a
    x, y = q @ u0, q @ lat
    return t, np.arctan2(y, x), np.hypot(x, y), dcam


def sector_thicknesses(
    t: np.ndarray,
    theta: np.ndarray,
    *,
    sector_deg: float,
    theta_max: float,
    curve_tol_mm: float,
    min_points: int = 3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Upper and lower boundary curve per azimuth sector.

    Within a sector, the upper curve is the median axial position of the points within
    ``curve_tol_mm`` of the sector's highest point, the lower curve likewise from the lowest.

    Returns
    -------
    centers : (S,) float64
        Sector centre azimuths, radians (only sectors with data).
    upper, lower : (S,) float64
        Axial positions of the two curves, mm.
    """
    edges = np.arange(-theta_max, theta_max + 1e-12, np.radians(sector_deg))
    if len(edges) < 2:
        edges = np.array([-theta_max, theta_max])
    idx = np.digitize(theta, edges) - 1
    inside = (idx >= 0) & (idx < len(edges) - 1)
    cs, up, lo = [], [], []
    order = np.argsort(idx[inside], kind="stable")
    ii, tt = idx[inside][order], t[inside][order]
    bounds = np.flatnonzero(np.diff(ii)) + 1
    for seg_i, seg_t in zip(np.split(ii, bounds), np.split(tt, bounds), strict=True):
        if len(seg_t) < min_points:
            continue
        hi, lo_ = seg_t.max(), seg_t.min()
        up.append(median(seg_t[seg_t >= hi - curve_tol_mm]))
        lo.append(median(seg_t[seg_t <= lo_ + curve_tol_mm]))
        cs.append(0.5 * (edges[seg_i[0]] + edges[seg_i[0] + 1]))
    return np.asarray(cs), np.asarray(up), np.asarray(lo)


def _sector_members(t: np.ndarray, theta: np.ndarray, edges: np.ndarray, tol: float, min_points: int = 3):
    """Indices of the upper-curve and lower-curve points of each sector (see sector_thicknesses)."""
    idx = np.digitize(theta, edges) - 1
    sel = np.flatnonzero((idx >= 0) & (idx < len(edges) - 1))
    if len(sel) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    order = sel[np.argsort(idx[sel], kind="stable")]
    ks = idx[order]
    starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    counts = np.diff(np.r_[starts, len(ks)])
    tt = t[order]
    tmax = np.maximum.reduceat(tt, starts)
    tmin = np.minimum.reduceat(tt, starts)
    big = np.repeat(counts >= min_points, counts)
    hi = np.repeat(tmax, counts)
    lo = np.repeat(tmin, counts)
    return order[big & (tt >= hi - tol)], order[big & (tt <= lo + tol)]


@dataclass(frozen=True)
class BandPlanes:
    """The band's two boundary planes (front at the disc margin, back) fitted to its outline.

    Attributes
    ----------
    axis : (3,) float64
        Common normal of both planes (the corrected head axis).
    upper_mm, lower_mm : float
        Plane offsets along ``axis`` from the band surface's axis point, mm.
    n_upper, n_lower : int
        Boundary points on the unoccluded part of each curve.
    support : int
        Harmonic mean of the upper and lower curve points on their planes (how planar the outline
        is; small when either curve is missing).
    rms_upper_mm, rms_lower_mm : float
        RMS axial residual of the boundary points on each plane, mm (NaN without points).
    """

    axis: np.ndarray
    upper_mm: float
    lower_mm: float
    n_upper: int
    n_lower: int
    support: int = 0
    rms_upper_mm: float = float("nan")
    rms_lower_mm: float = float("nan")

    @property
    def thickness_mm(self) -> float:
        return float(self.upper_mm - self.lower_mm)


def fit_band_planes(
    boundary_points: np.ndarray,
    point: np.ndarray,
    axis: np.ndarray,
    *,
    theta_max: float,
    sector_deg: float = 4.0,
    tol_mm: float = 1.0,
    k_in: float = 2.5,
    k_inner: float = 1.5,
    iters: int = 3,
    tilt: bool = True,
    max_tilt_deg: float = 12.0,
    tilt_step_deg: float = 1.5,
    envelope_q: float = 0.03,
) -> BandPlanes:
    """Fit the two boundary curves of the rim band as parallel planes, ignoring occlusion dents.

    The unoccluded front curve (disc margin) and back curve of the band are planar circles
    perpendicular to the head axis. Per azimuth sector the highest and lowest boundary points are
    curve candidates; petals hanging over the margin push the upper candidates down and bracts
    push the lower ones up, never the other way. The tilt of the axis that puts the most candidates
    on the upper and lower envelopes (a Hough-like grid search) is refined by least squares on the
    envelope points; the common normal of the two planes is the corrected axis (``tilt``).

    Parameters
    ----------
    boundary_points : (N, 3) float
        The band outline on the band surface, mm.
    point, axis : (3,) float
        Current axis line.
    theta_max : float, keyword-only
        Azimuth half-range used (radians, 0 = towards the camera).
    sector_deg, tol_mm : keyword-only
        Sector width and the curve tolerance (about one pixel).
    k_in : float, keyword-only
        Half-width of an envelope, in ``tol_mm``.
    k_inner : float, keyword-only
        Width of the envelope's inner side (towards the other curve) in the final least squares,
        in ``tol_mm``: occlusion dents lie on that side.
    iters : int, keyword-only
        Least-squares refinement rounds.
    tilt : bool, keyword-only
        Also correct the axis direction (else only the offsets are fitted).
    max_tilt_deg, tilt_step_deg : float, keyword-only
        Range and step of the tilt search.
    envelope_q : float, keyword-only
        Quantile of the curve candidates that places each envelope (its upper/lower tail).

    Returns
    -------
    BandPlanes

    Raises
    ------
    MeasurementError
        No sector with boundary points faces the camera.
    """
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    c = np.asarray(point, dtype=np.float64)
    p = np.asarray(boundary_points, dtype=np.float64)
    t, theta, _, _ = cylindrical_coordinates(p, c, a)
    edges = np.arange(-theta_max, theta_max + 1e-12, np.radians(sector_deg))
    if len(edges) < 2:
        edges = np.array([-theta_max, theta_max])
    iu, il = _sector_members(t, theta, edges, tol_mm)
    if len(iu) == 0:
        raise MeasurementError(
            "no band sector faces the camera: the disc edge is not visible between the silhouette limbs"
        )
    ref = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = cross3(a, ref)
    e1 /= np.linalg.norm(e1)
    e2 = cross3(a, e1)
    q = p - c
    xu, yu, tu = q[iu] @ e1, q[iu] @ e2, t[iu]
    xl, yl, tl = q[il] @ e1, q[il] @ e2, t[il]
    band_w = k_in * tol_mm
    inner_w = k_inner * tol_mm

    def envelope(tt_u, tt_l):
        """Upper/lower envelope levels and how many candidates lie within band_w of them."""
        if tt_u.ndim == 1:
            cu, cl = _quantile(tt_u, 1.0 - envelope_q), _quantile(tt_l, envelope_q)
        else:  # one row per candidate tilt
            cu = quantile_rows(tt_u, 1.0 - envelope_q)[:, None]
            cl = quantile_rows(tt_l, envelope_q)[:, None]
        nu = np.count_nonzero((tt_u > cu - band_w) & (tt_u < cu + band_w), axis=-1)
        nl = np.count_nonzero((tt_l < cl + band_w) & (tt_l > cl - band_w), axis=-1)
        return (cu, cl, nu + nl) if tt_u.ndim == 1 else (cu[:, 0], cl[:, 0], nu + nl)

    eps = np.zeros(2)
    if tilt and len(iu) + len(il) >= 12:
        # Hough-like search of the tilt that makes both envelopes flattest (most points on them)
        # coarse-to-fine: a 4x step over the whole range, then the fine step around the best
        centre = np.zeros(2)
        for half, step in ((max_tilt_deg, 4 * tilt_step_deg), (2 * tilt_step_deg, tilt_step_deg)):
            g = np.radians(np.arange(-half, half + 1e-9, step))
            g1, g2 = (m.ravel() for m in np.meshgrid(g, g))
            e_1, e_2 = centre[0] + g1, centre[1] + g2
            _, _, score = envelope(tu[None] + e_1[:, None] * xu[None] + e_2[:, None] * yu[None],
                                   tl[None] + e_1[:, None] * xl[None] + e_2[:, None] * yl[None])
            best = int(np.argmax(score - 1e-3 * (e_1**2 + e_2**2)))  # ties: the smallest tilt
            centre = np.array([e_1[best], e_2[best]])
        eps = centre
    c_up, c_lo, _ = envelope(tu + eps[0] * xu + eps[1] * yu, tl + eps[0] * xl + eps[1] * yl)
    c_up, c_lo = float(c_up), float(c_lo)
    wu = np.ones(len(iu), bool)
    wl = np.ones(len(il), bool)
    for _ in range(max(1, iters)):
        ru = tu + eps[0] * xu + eps[1] * yu - c_up
        rl = tl + eps[0] * xl + eps[1] * yl - c_lo
        # asymmetric windows: dents lie on the inner side of each envelope, so accept less there
        wu = (ru > -inner_w) & (ru < band_w)
        wl = (rl < inner_w) & (rl > -band_w)
        nu, nl = int(wu.sum()), int(wl.sum())
        if nu == 0 or nl == 0:
            break
        if tilt and nu + nl >= 12:
            A = np.zeros((nu + nl, 4))
            A[:nu, 0], A[:nu, 1], A[:nu, 2] = xu[wu], yu[wu], -1.0
            A[nu:, 0], A[nu:, 1], A[nu:, 3] = xl[wl], yl[wl], -1.0
            b = -np.concatenate([tu[wu], tl[wl]])
            sol, *_ = np.linalg.lstsq(A, b, rcond=None)
            eps, c_up, c_lo = sol[:2], float(sol[2]), float(sol[3])
        else:
            c_up = float(np.mean(tu[wu] + eps[0] * xu[wu] + eps[1] * yu[wu]))
            c_lo = float(np.mean(tl[wl] + eps[0] * xl[wl] + eps[1] * yl[wl]))
    a_new = a + eps[0] * e1 + eps[1] * e2
    scale = np.linalg.norm(a_new)
    a_new = a_new / scale
    ru = tu + eps[0] * xu + eps[1] * yu - c_up
    rl = tl + eps[0] * xl + eps[1] * yl - c_lo
    wu, wl = np.abs(ru) < band_w, np.abs(rl) < band_w
    nu, nl = int(wu.sum()), int(wl.sum())
    support = int(round(2.0 * nu * nl / (nu + nl))) if nu + nl else 0  # both curves must be planar
    rms_u = float(np.sqrt(np.mean(ru[wu] ** 2))) / scale if nu else float("nan")
    rms_l = float(np.sqrt(np.mean(rl[wl] ** 2))) / scale if nl else float("nan")
    # the offsets were measured along a + eps (not unit): rescale to the unit axis
    return BandPlanes(a_new, c_up / scale, c_lo / scale, int(wu.sum()), int(wl.sum()), support, rms_u, rms_l)


def visible_theta_max(band, *, limb_margin_deg: float, sector_deg: float) -> float:
    """Half-range of azimuths (radians) that face the camera, ``limb_margin_deg`` inside the
    silhouette tangent of the band surface."""
    c = np.asarray(band.point, dtype=np.float64)
    a = np.asarray(band.axis, dtype=np.float64)
    v = -c - np.dot(-c, a) * a
    dcam = float(np.linalg.norm(v))
    r = float(band.radius_mm)
    limb = np.arccos(np.clip(r / dcam, -1.0, 1.0)) if dcam > r else np.pi / 2
    theta_max = limb - np.radians(limb_margin_deg)
    return float(max(theta_max, np.radians(sector_deg)))


def measure_thickness(
    boundary_points: np.ndarray,
    band,
    *,
    method: str = "planes",
    sector_deg: float = 4.0,
    limb_margin_deg: float = 25.0,
    quantile: float = 0.85,
    curve_tol_mm: float = 1.0,
    band_points: np.ndarray | None = None,
    envelope_q: float = 0.03,
) -> ThicknessResult:
    """Rim thickness from the band's 3-D boundary points and its fitted surface.

    Parameters
    ----------
    boundary_points : (N, 3) float
        The band region's boundary placed on the band surface (mm, camera frame).
    band : sunkit.cloud.Cylinder
        The fitted band surface; only its axis line (``point``, ``axis``) and radius are used.
    method : {"planes", "sectors", "curves", "extent"}, keyword-only
        ``planes``: distance between the two boundary planes of :func:`fit_band_planes` (axis
        kept); ``sectors``: upper quantile of the per-sector thickness (both curves of one sector);
        ``curves``: upper quantile of the upper curve minus lower quantile of the lower curve
        (sectors may differ); ``extent``: 1-99 % extent of ``band_points`` (or of the boundary)
        along the axis.
    sector_deg : float, keyword-only
        Sector width.
    limb_margin_deg : float, keyword-only
        Sectors within this angle of the silhouette tangent are dropped.
    quantile : float, keyword-only
        Upper quantile over sectors.
    curve_tol_mm : float, keyword-only
        Band of axial positions that forms a curve within a sector (about one pixel).
    band_points : (M, 3) float or None, keyword-only
        Interior band points, for ``extent``.
    envelope_q : float, keyword-only
        ``planes``: the tail quantile of the per-sector extremes that places each plane
        (:func:`fit_band_planes`).

    Returns
    -------
    ThicknessResult

    Raises
    ------
    MeasurementError
        No usable sector (nothing of the band faces the camera).
    """
    p = np.asarray(boundary_points, dtype=np.float64).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) < 6:
        raise MeasurementError(f"thickness needs at least 6 band boundary points, got {len(p)}")
    t, theta, _, _ = cylindrical_coordinates(p, band.point, band.axis)
    src = p if band_points is None else np.asarray(band_points, dtype=np.float64)
    ts = (src - band.point) @ (band.axis / np.linalg.norm(band.axis))
    extent = float(np.percentile(ts, 99) - np.percentile(ts, 1)) if len(ts) else float("nan")
    theta_max = visible_theta_max(band, limb_margin_deg=limb_margin_deg, sector_deg=sector_deg)
    if method == "planes":
        pl = fit_band_planes(p, band.point, band.axis, theta_max=theta_max, sector_deg=sector_deg,
                             tol_mm=curve_tol_mm, tilt=False, envelope_q=envelope_q)
        cs, up, lo = sector_thicknesses(t, theta, sector_deg=sector_deg, theta_max=theta_max,
                                        curve_tol_mm=curve_tol_mm)
        med = float(np.median(up - lo)) if len(cs) else float("nan")
        # the planes are envelopes of the outline: never wider than the outline itself
        span = float(up.max() - lo.min()) if len(cs) else float("nan")
        value = float(min(pl.thickness_mm, span + 2 * curve_tol_mm)) if np.isfinite(span) else pl.thickness_mm
        return ThicknessResult(value, extent, med, len(cs), "planes", pl.n_upper, pl.n_lower, pl.upper_mm,
                               pl.lower_mm, pl.rms_upper_mm, pl.rms_lower_mm)
    cs, up, lo = sector_thicknesses(t, theta, sector_deg=sector_deg, theta_max=theta_max, curve_tol_mm=curve_tol_mm)
    if method == "extent":
        med = float(np.median(up - lo)) if len(cs) else float("nan")
        return ThicknessResult(extent, extent, med, len(cs), "extent")
    if len(cs) == 0:
        raise MeasurementError(
            "no band sector faces the camera: the disc edge is not visible between the silhouette limbs"
        )
    th = up - lo
    if method == "sectors":
        value = float(np.quantile(th, quantile))
    elif method == "curves":
        value = float(np.quantile(up, quantile) - np.quantile(lo, 1.0 - quantile))
    else:
        raise MeasurementError(f"measure_thickness: method must be planes, sectors, curves or extent, got {method!r}")
    return ThicknessResult(value, extent, float(np.median(th)), len(cs), method)
