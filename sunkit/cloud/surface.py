"""Robust surface models fitted to interior depth, and exact ray intersection with them.

Depth at a region's border is the noisiest there is (flying pixels, grazing angles, mixed
foreground/background), while depth inside a region is plentiful and well behaved. sunkit therefore
fits a smooth surface to the interior of a region and places the region's 2-D boundary on it by
intersecting the boundary pixels' viewing rays with that surface. Two models cover the sunflower
head: a quadric height field over a plane (the disc surface: flat, domed or slightly concave) and a
right circular cylinder (the rim band of the receptacle, seen from the side).

All lengths are millimetres in the camera frame (x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from sunkit.cloud.fastnp import median as _median
from sunkit.cloud.fastnp import quantile as _quantile
from sunkit.errors import MeasurementError

__all__ = [
    "HeightSurface",
    "Cylinder",
    "robust_scale",
    "fit_plane",
    "fit_height_surface",
    "fit_cylinder",
    "orient_towards_camera",
]


def robust_scale(residuals: np.ndarray) -> float:
    """Normal-consistent median absolute deviation (1.4826 x MAD) of residuals, in their unit."""
    r = np.asarray(residuals, dtype=np.float64)
    if r.size == 0:
        return 0.0
    return float(1.4826 * _median(np.abs(r - _median(r))))


def _mad0(r: np.ndarray) -> float:
    """1.4826 x median |r| (the scale of residuals about zero, as IRLS needs)."""
    return float(1.4826 * _median(np.abs(r))) if r.size else 0.0


def _tukey(r: np.ndarray, c: float) -> np.ndarray:
    u = r / c
    w = (1.0 - u * u) ** 2
    w[np.abs(u) >= 1.0] = 0.0
    return w


def cross3(a, b) -> np.ndarray:
    """Cross product of two 3-vectors (much cheaper than ``np.cross`` for single vectors)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def orient_towards_camera(normal: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Flip a unit normal so that it points from ``point`` towards the camera origin."""
    n = np.asarray(normal, dtype=np.float64)
    return -n if float(np.dot(n, -np.asarray(point, dtype=np.float64))) < 0 else n


def _frame_from_normal(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing ``n`` to a right-handed frame (e1, e2, n), e1 near camera x."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = ref - np.dot(ref, n) * n
    e1 /= np.linalg.norm(e1)
    e2 = cross3(n, e1)
    return e1, e2


@dataclass(frozen=True)
class HeightSurface:
    """A quadric height field ``h(s, t)`` over a plane, in millimetres.

    A point of the surface is ``origin + s * e1 + t * e2 + h(s, t) * normal`` with
    ``h = c0 + c1 s + c2 t + c3 s^2 + c4 s t + c5 t^2``; ``normal`` points towards the camera.

    Attributes
    ----------
    origin : (3,) float64
        Centroid of the fitted points, mm.
    e1, e2, normal : (3,) float64
        Right-handed orthonormal frame; ``normal`` is the fitted plane's normal towards the camera.
    coeffs : (6,) float64
        Height coefficients (all zero but the first three for a plane).
    scale_mm : float
        Robust scale (1.4826 MAD) of the inlier residuals.
    n_inliers : int
        Points with non-zero final weight.
    """

    origin: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    normal: np.ndarray
    coeffs: np.ndarray
    scale_mm: float
    n_inliers: int

    def local(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) local coordinates (s, t, w) of camera-frame points."""
        q = np.asarray(points, dtype=np.float64) - self.origin
        return np.column_stack([q @ self.e1, q @ self.e2, q @ self.normal])

    def height(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        c = self.coeffs
        return c[0] + c[1] * s + c[2] * t + c[3] * s * s + c[4] * s * t + c[5] * t * t

    def residuals(self, points: np.ndarray) -> np.ndarray:
        """(N,) signed distance along ``normal`` from the surface, mm."""
        loc = self.local(points)
        return loc[:, 2] - self.height(loc[:, 0], loc[:, 1])

    def surface_normals(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) unit normals of the height field at the (s, t) of ``points``."""
        loc = self.local(points)
        s, t = loc[:, 0], loc[:, 1]
        c = self.coeffs
        hs = c[1] + 2 * c[3] * s + c[4] * t
        ht = c[2] + c[4] * s + 2 * c[5] * t
        n = self.normal[None, :] - hs[:, None] * self.e1[None, :] - ht[:, None] * self.e2[None, :]
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def mean_normal(self) -> np.ndarray:
        """(3,) unit normal of the plane part (the best-fit plane through the fitted points)."""
        c = self.coeffs
        n = self.normal - c[1] * self.e1 - c[2] * self.e2
        return n / np.linalg.norm(n)

    def intersect_rays(self, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Intersect camera rays ``x = lam * ray`` with the surface.

        Parameters
        ----------
        rays : (N, 3) float
            Ray directions from the camera origin (any length; ``pixel_rays`` gives unit z).

        Returns
        -------
        points : (N, 3) float64
            Intersection points, mm (for a ray that misses the quadric, the linearised solution).
        hit : (N,) bool
            True where the ray truly meets the quadric.
        """
        r = np.asarray(rays, dtype=np.float64)
        o = self.origin
        # local coordinates along the ray: s = lam*ds - os, etc.
        ds, dt, dw = r @ self.e1, r @ self.e2, r @ self.normal
        os_, ot, ow = o @ self.e1, o @ self.e2, o @ self.normal
        c = self.coeffs
        # w(lam) - h(s(lam), t(lam)) = 0  ->  A lam^2 + B lam + C = 0
        a2 = -(c[3] * ds * ds + c[4] * ds * dt + c[5] * dt * dt)
        b1 = dw - (c[1] * ds + c[2] * dt) + (2 * c[3] * ds * os_ + c[4] * (ds * ot + dt * os_) + 2 * c[5] * dt * ot)
        c0 = np.full(len(r), -ow - (c[0] - c[1] * os_ - c[2] * ot + c[3] * os_ * os_ + c[4] * os_ * ot + c[5] * ot * ot))
        with np.errstate(divide="ignore", invalid="ignore"):
            lam_lin = -c0 / b1
        lam = lam_lin.copy()
        hit = np.isfinite(lam_lin)
        quad = np.abs(a2) > 1e-12 * np.maximum(np.abs(b1), 1e-300)
        if np.any(quad):
            A, B, C = a2[quad], b1[quad], c0[quad]
            disc = B * B - 4 * A * C
            ok = disc >= 0
            sq = np.sqrt(np.where(ok, disc, 0.0))
            # numerically stable roots; take the one nearest the linear (plane) solution
            qq = -0.5 * (B + np.copysign(sq, B))
            with np.errstate(divide="ignore", invalid="ignore"):
                r1 = qq / A
                r2 = C / qq
            ref = lam_lin[quad]
            pick = np.where(np.abs(r1 - ref) < np.abs(r2 - ref), r1, r2)
            good = ok & np.isfinite(pick)
            lam[quad] = np.where(good, pick, ref)  # missed: keep the linearised solution
            hit[quad] &= good
        return lam[:, None] * r, hit & (lam > 0)


def fit_plane(points: np.ndarray, *, iters: int = 4, tukey_c: float = 4.685) -> HeightSurface:
    """Robust plane (IRLS with Tukey's biweight on the PCA plane residuals).

    Parameters
    ----------
    points : (N, 3) float
        Millimetres; N >= 3.
    iters : int, keyword-only
        Reweighting iterations.
    tukey_c : float, keyword-only
        Tukey constant in units of the robust residual scale.

    Returns
    -------
    HeightSurface
        With only the constant height term (``coeffs[1:] == 0``); ``normal`` towards the camera.
    """
    return fit_height_surface(points, degree=1, iters=iters, tukey_c=tukey_c)


def _weighted_plane(p: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sw = w.sum()
    c = (p * w[:, None]).sum(0) / sw
    q = (p - c) * np.sqrt(w)[:, None]
    _, _, vt = np.linalg.svd(q.T @ q)
    return c, vt[2]


def fit_height_surface(
    points: np.ndarray,
    *,
    degree: int = 2,
    iters: int = 5,
    tukey_c: float = 4.685,
    max_points: int = 20000,
) -> HeightSurface:
    """Robust quadric (``degree=2``) or plane (``degree=1``) height field over the best-fit plane.

    Iteratively reweighted least squares with Tukey's biweight; the residual scale is re-estimated
    each iteration from the MAD. Deterministic: subsampling (above ``max_points``) takes every k-th
    point.

    Parameters
    ----------
    points : (N, 3) float
        Millimetres; N >= 6 (degree 2) or 3 (degree 1).
    degree : {1, 2}, keyword-only
    iters : int, keyword-only
    tukey_c : float, keyword-only
    max_points : int, keyword-only

    Returns
    -------
    HeightSurface

    Raises
    ------
    MeasurementError
        Too few points, or a degenerate (collinear) set.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    need = 6 if degree == 2 else 3
    if len(p) < need * 2:
        raise MeasurementError(f"surface fit needs at least {need * 2} points, got {len(p)}")
    if len(p) > max_points:
        p = p[:: int(np.ceil(len(p) / max_points))]
    w = np.ones(len(p))
    c, n = _weighted_plane(p, w)
    n = orient_towards_camera(n, c)
    e1, e2 = _frame_from_normal(n)
    q = p - c
    s, t, h = q @ e1, q @ e2, q @ n
    if degree == 2:
        span = max(np.ptp(s), np.ptp(t), 1e-9)
        sn, tn = s / span, t / span  # conditioning
        X = np.column_stack([np.ones_like(s), sn, tn, sn * sn, sn * tn, tn * tn])
    else:
        span = 1.0
        X = np.column_stack([np.ones_like(s), s, t])
    coef = np.zeros(X.shape[1])
    scale = 0.0
    for _ in range(max(1, iters)):
        sw = np.sqrt(w)
        coef, *_ = np.linalg.lstsq(X * sw[:, None], h * sw, rcond=None)
        r = h - X @ coef
        scale = _mad0(r[w > 0]) if np.any(w > 0) else _mad0(r)
        if scale <= 1e-9:
            break
        w = _tukey(r, tukey_c * scale)
        if np.count_nonzero(w) < need * 2:
            raise MeasurementError("surface fit: too few inliers after robust reweighting")
    if degree == 2:
        k = np.array([1, 1 / span, 1 / span, 1 / span**2, 1 / span**2, 1 / span**2])
        coeffs = coef * k
    else:
        coeffs = np.concatenate([coef, np.zeros(3)])
    if not np.all(np.isfinite(coeffs)):
        raise MeasurementError("surface fit: degenerate point set (non-finite coefficients)")
    return HeightSurface(
        origin=c, e1=e1, e2=e2, normal=n, coeffs=coeffs, scale_mm=float(scale), n_inliers=int(np.count_nonzero(w))
    )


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
        a0 = _grid_axis(p)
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
        scale = _mad0(r[w > 0])
        if scale <= 1e-9:
            break
        w = _tukey(r, tukey_c * scale)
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
        scale = _mad0(r[w > 0])
        if scale <= 1e-9:
            break
        w = _tukey(r, tukey_c * scale)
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
        ql, qh = _quantile(lx, [0.005, 0.995])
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
    return float(_median(np.abs(res))), float(r)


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


def _grid_axis(p: np.ndarray, n_steps: int = 11, max_deg: float = 40.0) -> np.ndarray:
    """Starting axis of a band patch: the direction, perpendicular to the band's long (lateral)
    direction and within ``max_deg`` of the image plane (a side view looks roughly perpendicular
    to the head axis), along which the points project best onto a circle (a coarse 1-D search)."""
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
