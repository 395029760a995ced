"""Robust cylinders and cones fitted to the rim band of a head seen from the side.

The rim band of the receptacle is a right circular cylinder, or a cone with a linear taper along
the head axis. Seen from the side only part of its circumference has depth, which is enough: the
curvature across the band fixes the radius and the straightness along it the axis. With the axis
direction known (the disc normal of the same view) the fit is linear (an algebraic circle in the
plane perpendicular to the axis); with a free axis it is a Levenberg-Marquardt solve started from
a coarse search of the axis (:func:`search_band_axis`). Both reweight with Tukey's biweight.

All lengths are millimetres in the camera frame (x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from sunkit.cloud.fastnp import cross3, median, quantile
from sunkit.cloud.robust import robust_scale_about_zero, tukey_weights
from sunkit.errors import MeasurementError

__all__ = ["Cylinder", "fit_cylinder", "band_frame", "search_band_axis"]


@dataclass(frozen=True)
class Cylinder:
    """A right circular cylinder, or a cone with a linear taper along its axis, in millimetres.

    The radius at axial coordinate ``t`` (from ``point``) is ``radius_mm + slope * t``
    (``slope = 0``: a cylinder).

    Attributes
    ----------
    point : (3,) float64
        A point on the axis (the foot of the perpendicular from the fitted points' centroid).
    axis : (3,) float64
        Unit axis direction (sign: towards the camera, ``axis . (-point) >= 0``).
    radius_mm : float
        Radius at ``point``.
    slope : float
        Radius change per mm along ``axis`` (dimensionless).
    scale_mm : float
        Robust scale of the radial residuals.
    n_inliers : int
    """

    point: np.ndarray
    axis: np.ndarray
    radius_mm: float
    scale_mm: float
    n_inliers: int
    slope: float = 0.0

    def radial(self, points: np.ndarray) -> np.ndarray:
        """(N,) distance of points from the axis, mm."""
        q = np.asarray(points, dtype=np.float64) - self.point
        perp = q - np.outer(q @ self.axis, self.axis)
        return np.linalg.norm(perp, axis=1)

    def axial(self, points: np.ndarray) -> np.ndarray:
        """(N,) coordinate of points along the axis from ``point``, mm."""
        return (np.asarray(points, dtype=np.float64) - self.point) @ self.axis

    def radius_at(self, t: np.ndarray) -> np.ndarray:
        """Radius (mm) at axial coordinates ``t`` (mm)."""
        return self.radius_mm + self.slope * np.asarray(t, dtype=np.float64)

    def residuals(self, points: np.ndarray) -> np.ndarray:
        """(N,) radial distance from the surface, mm (positive outside)."""
        return self.radial(points) - self.radius_at(self.axial(points))

    def intersect_rays(self, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest intersection of camera rays ``x = lam * ray`` with the surface.

        Returns
        -------
        points : (N, 3) float64
            The front (nearest positive) intersection; for a ray that misses (a silhouette ray
            passing just outside), its point of closest approach to the axis.
        hit : (N,) bool
        """
        r = np.asarray(rays, dtype=np.float64)
        a, c = self.axis, self.point
        ra = r @ a
        ca = float(c @ a)
        dp = r - np.outer(ra, a)
        cp = c - ca * a
        g = self.radius_mm - self.slope * ca
        h = self.slope * ra
        A = np.einsum("ij,ij->i", dp, dp) - h * h
        B = -2.0 * dp @ cp - 2.0 * g * h
        C = float(cp @ cp) - g * g
        disc = B * B - 4 * A * C
        ok = (disc >= 0) & (A > 0)
        sq = np.sqrt(np.where(ok, disc, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.where(ok, (-B - sq) / (2 * A), -B / (2 * A))
        x = lam[:, None] * r
        # a cone's squared equation also holds on its mirrored nappe (negative radius): not a hit
        ok &= self.radius_at((x - c) @ a) > 0
        return x, ok & (lam > 0)


def fit_cylinder(
    points: np.ndarray,
    *,
    axis: np.ndarray | None = None,
    axis_guess: np.ndarray | None = None,
    taper: bool = False,
    radius_mm: float | None = None,
    slope_sd: float = 0.1,
    iters: int = 3,
    tukey_c: float = 4.685,
    max_points: int = 800,
) -> Cylinder:
    """Robust right circular cylinder (or linearly tapered cone) through a band of points.

    Parameters
    ----------
    points : (N, 3) float
        Millimetres; a band seen from the side covers only part of the circumference, which is
        enough: the curvature across the band fixes the radius and the straightness along it the axis.
    axis : (3,) float or None, keyword-only
        Fixed axis direction (e.g. the disc normal from the same view); only the axis position, the
        radius (and the taper) are fitted.
    axis_guess : (3,) float or None, keyword-only
        Starting direction when the axis is free; by default from a coarse search of the direction
        along which the points project best onto a circle.
    taper : bool, keyword-only
        Also fit a linear radius change along the axis (a cone).
    radius_mm : float or None, keyword-only
        With ``axis``: a known radius (e.g. from the band's silhouette); only the axis position is
        fitted (a cylinder).
    slope_sd : float, keyword-only
        Scale of the Gaussian prior on the taper slope (radius change per mm of axis), in units of
        the residual scale: it only matters when the band is too short to fix the taper.
    iters : int, keyword-only
        Robust reweighting rounds (each a Levenberg-Marquardt solve).
    tukey_c : float, keyword-only
    max_points : int, keyword-only
        Deterministic subsampling for the nonlinear solve.

    Returns
    -------
    Cylinder

    Raises
    ------
    MeasurementError
        Too few points or no convergence to a finite surface.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) < 30:
        raise MeasurementError(f"cylinder fit needs at least 30 points, got {len(p)}")
    if axis is not None:
        if len(p) > max_points:
            p = p[:: int(np.ceil(len(p) / max_points))]
        return _fit_fixed_axis(p, np.asarray(axis, dtype=np.float64), taper=taper and radius_mm is None,
                               iters=iters, tukey_c=tukey_c, radius_mm=radius_mm)
    if len(p) > max_points:
        p = p[:: int(np.ceil(len(p) / max_points))]
    cen = p.mean(0)
    if axis is not None:
        a0 = np.asarray(axis, dtype=np.float64)
        a0 = a0 / np.linalg.norm(a0)
    elif axis_guess is not None:
        a0 = np.asarray(axis_guess, dtype=np.float64)
        a0 = a0 / np.linalg.norm(a0)
    else:
        a0 = search_band_axis(p)
    # the axis starts behind the band (away from the camera) by an initial radius
    view = cen / np.linalg.norm(cen)
    u = view - np.dot(view, a0) * a0
    u /= np.linalg.norm(u)
    lat = cross3(a0, u)
    q = p - cen
    x_l, z_l = q @ lat, q @ u
    A = np.column_stack([x_l * x_l, x_l, np.ones_like(x_l)])
    k2 = np.linalg.lstsq(A, z_l, rcond=None)[0][0]
    r0 = 1.0 / (2.0 * k2) if k2 > 1e-6 else max(np.ptp(x_l) / 2.0, 10.0)
    r0 = float(np.clip(r0, 5.0, 5000.0))
    c0 = cen + u * r0
    free = axis is None

    def unpack(x):
        a = a0 + x[3] * lat + x[4] * u if free else a0
        a = a / np.linalg.norm(a)
        cpt = c0 + x[0] * lat + x[1] * u
        k = x[-1] if taper else 0.0
        return cpt, a, x[2], k

    def resid(x, pts, sw):
        cpt, a, rad, k = unpack(x)
        qq = pts - cpt
        t = qq @ a
        perp = qq - np.outer(t, a)
        # taper measured from the centroid's axial position, so rad is the radius there
        t0 = (cen - cpt) @ a
        res = (np.linalg.norm(perp, axis=1) - (rad + k * (t - t0))) * sw
        if taper:  # weak prior |slope| ~ slope_sd: keeps short bands from tilting into cones
            res = np.append(res, k / slope_sd * prior_w)
        return res

    x = np.array([0.0, 0.0, r0] + ([0.0, 0.0] if free else []) + ([0.0] if taper else []))
    w = np.ones(len(p))
    scale = 0.0
    prior_w = 1.0
    for _ in range(max(1, iters)):
        sol = least_squares(resid, x, args=(p, np.sqrt(w)), method="lm", max_nfev=300)
        x = sol.x
        r = resid(x, p, np.ones(len(p)))[: len(p)]
        scale = robust_scale_about_zero(r[w > 0])
        if scale <= 1e-9:
            break
        w = tukey_weights(r, tukey_c * scale)
        prior_w = scale  # the prior in units of the residual scale
        if np.count_nonzero(w) < 30:
            raise MeasurementError("cylinder fit: too few inliers after robust reweighting")
    cpt, a, rad, k = unpack(x)
    if not (np.all(np.isfinite(cpt)) and np.isfinite(rad) and np.isfinite(k)) or rad <= 0:
        raise MeasurementError("cylinder fit did not converge to a finite surface")
    cpt = cpt + np.dot(cen - cpt, a) * a  # axis point at the centroid's height
    if np.dot(a, -cpt) < 0:
        a, k = -a, -k
    return Cylinder(
        point=cpt, axis=a, radius_mm=float(rad), scale_mm=float(scale), n_inliers=int(np.count_nonzero(w)),
        slope=float(k),
    )


def _lstsq_small(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least squares of a tall, well-conditioned ``(N, k)`` system with k <= 5 by the normal
    equations (a third of ``np.linalg.lstsq``'s time at N ~ 800), falling back to ``lstsq`` when
    the normal matrix is near singular (condition above 1e10)."""
    ata = A.T @ A
    if np.linalg.cond(ata) < 1e10:
        return np.linalg.solve(ata, A.T @ b)
    return np.linalg.lstsq(A, b, rcond=None)[0]


def _algebraic_cone(x, y, t, w, taper: bool):
    """Weighted algebraic fit of x^2 + y^2 = 2 cx x + 2 cy y + c0 (+ c1 t + c2 t^2)."""
    cols = [x, y, np.ones_like(x)] + ([t, t * t] if taper else [])
    A = np.column_stack(cols) * w[:, None]
    b = (x * x + y * y) * w
    sol = _lstsq_small(A, b)
    cx, cy = sol[0] / 2, sol[1] / 2
    c0 = sol[2] + cx * cx + cy * cy
    c1, c2 = (sol[3], sol[4]) if taper else (0.0, 0.0)
    r2 = c0 + c1 * t + c2 * t * t
    r = np.sqrt(np.maximum(r2, 1e-9))
    return cx, cy, c0, c1, c2, np.hypot(x - cx, y - cy) - r


def _fit_fixed_axis(p: np.ndarray, axis: np.ndarray, *, taper: bool, iters: int, tukey_c: float,
                    max_slope: float = 0.6, radius_mm: float | None = None) -> Cylinder:
    """Cylinder/cone with a given axis direction: a linear (algebraic) fit in the plane
    perpendicular to the axis, reweighted with Tukey's biweight; fast and deterministic."""
    a = axis / np.linalg.norm(axis)
    cen = p.mean(0)
    ref = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = cross3(a, ref)
    e1 /= np.linalg.norm(e1)
    e2 = cross3(a, e1)
    q = p - cen
    x, y, t = q @ e1, q @ e2, q @ a
    w = np.ones(len(p))
    scale = 0.0
    cx = cy = c0 = c1 = c2 = 0.0
    for _ in range(max(1, iters)):
        cx, cy, c0, c1, c2, r = _algebraic_cone(x, y, t, w, taper)
        scale = robust_scale_about_zero(r[w > 0])
        if scale <= 1e-9:
            break
        w = tukey_weights(r, tukey_c * scale)
        if np.count_nonzero(w) < 30:
            raise MeasurementError("cylinder fit: too few inliers after robust reweighting")
    if not np.all(np.isfinite([cx, cy, c0, c1, c2])):
        raise MeasurementError("cylinder fit did not converge to a finite surface")
    rad = float(np.sqrt(max(c0, 1e-9)))
    slope = float(c1 / (2 * rad)) if taper else 0.0  # d r / d t at the centroid's height
    if taper:
        # keep the cone only when it is plausible and fits clearly better than a cylinder
        cyl = _fit_fixed_axis(p, axis, taper=False, iters=iters, tukey_c=tukey_c)
        if abs(slope) > max_slope or scale > 0.9 * cyl.scale_mm:
            return cyl
    # a band cannot be narrower than its visible chord: R >= half the lateral extent
    view = cen / np.linalg.norm(cen)
    lat = cross3(a, view)
    if np.linalg.norm(lat) > 1e-6:
        lat /= np.linalg.norm(lat)
        lx = q @ lat
        ql, qh = quantile(lx, [0.005, 0.995])
        half_chord = 0.5 * float(qh - ql)
        if radius_mm is not None:
            rad, slope = float(radius_mm), 0.0
            cx, cy = _circle_centre_fixed_radius(x, y, w, rad, view @ e1, view @ e2)
        elif rad < half_chord:
            rad = half_chord
            cx, cy = _circle_centre_fixed_radius(x, y, w, rad, view @ e1, view @ e2)
    cpt = cen + cx * e1 + cy * e2
    if np.dot(a, -cpt) < 0:
        a, slope = -a, -slope
    return Cylinder(point=cpt, axis=a, radius_mm=rad, scale_mm=float(scale), n_inliers=int(np.count_nonzero(w)),
                    slope=slope)


def _circle_centre_fixed_radius(x, y, w, rad, vx, vy, iters: int = 8) -> tuple[float, float]:
    """Centre of a circle of given radius through weighted 2-D points (Gauss-Newton), starting
    one radius behind the points along the view direction (vx, vy)."""
    n = np.hypot(vx, vy)
    vx, vy = (vx / n, vy / n) if n > 1e-9 else (0.0, 1.0)
    cx, cy = float(np.average(x, weights=w + 1e-12) + rad * vx), float(np.average(y, weights=w + 1e-12) + rad * vy)
    sw = np.sqrt(w)
    for _ in range(iters):
        dx, dy = x - cx, y - cy
        d = np.maximum(np.hypot(dx, dy), 1e-9)
        r = (d - rad) * sw
        J = np.column_stack([-dx / d, -dy / d]) * sw[:, None]
        step, *_ = np.linalg.lstsq(J, -r, rcond=None)
        cx, cy = cx + step[0], cy + step[1]
        if np.hypot(*step) < 1e-4:
            break
    return cx, cy


def _circle_rms(xy: np.ndarray) -> tuple[float, float]:
    x, y = xy[:, 0], xy[:, 1]
    A = np.column_stack([x, y, np.ones_like(x)])
    sol, *_ = np.linalg.lstsq(A, x * x + y * y, rcond=None)
    cx, cy = sol[0] / 2, sol[1] / 2
    r = np.sqrt(max(sol[2] + cx * cx + cy * cy, 1e-9))
    res = np.hypot(x - cx, y - cy) - r
    return float(median(np.abs(res))), float(r)


def band_frame(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Frame of a rim-band patch seen from the side.

    Parameters
    ----------
    p : (N, 3) float64
        Band points, mm, camera frame.

    Returns
    -------
    q : (N, 3) float64
        The points relative to their centroid, mm.
    lat : (3,) float64
        The band's long (lateral) direction: its largest principal axis.
    v : (3,) float64
        The viewing direction made perpendicular to ``lat``.
    w : (3,) float64
        ``lat x v``: in the image plane, perpendicular to the band, i.e. the head axis of a view
        taken exactly perpendicular to it.
    """
    cen = p.mean(0)
    q = p - cen
    _, vecs = np.linalg.eigh(q.T @ q)
    lat = vecs[:, 2]
    view = cen / np.linalg.norm(cen)
    v = view - np.dot(view, lat) * lat
    v /= np.linalg.norm(v)
    return q, lat, v, cross3(lat, v)



def search_band_axis(p: np.ndarray, n_steps: int = 11, max_deg: float = 40.0) -> np.ndarray:
    """Starting axis of a band patch, from a coarse 1-D search.

    The candidates are perpendicular to the band's long (lateral) direction and within ``max_deg``
    of the image plane (a side view looks roughly perpendicular to the head axis); the one along
    which the points project best onto a circle wins.

    Parameters
    ----------
    p : (N, 3) float64
        Band points, mm, camera frame.
    n_steps : int
        Candidate directions, evenly spaced in angle.
    max_deg : float
        Largest angle of a candidate out of the image plane, degrees.

    Returns
    -------
    (3,) float64
        Unit axis direction (``w`` of :func:`band_frame` when no candidate fits a circle).
    """
    q, lat, v, w = band_frame(p)
    best, best_a = np.inf, w
    sub = q[:: max(1, len(q) // 600)]
    for phi in np.radians(np.linspace(-max_deg, max_deg, n_steps)):
        a = np.cos(phi) * w + np.sin(phi) * v
        e1 = lat
        e2 = cross3(a, e1)
        err, r = _circle_rms(np.column_stack([sub @ e1, sub @ e2]))
        if err < best and r > 1.0:
            best, best_a = err, a
    return best_a
