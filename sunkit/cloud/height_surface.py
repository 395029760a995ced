"""Robust quadric height fields fitted to interior depth, and exact ray intersection with them.

Depth at a region's border is the noisiest there is (flying pixels, grazing angles, mixed
foreground/background), while depth inside a region is plentiful and well behaved. sunkit therefore
fits a smooth surface to the interior of a region and places the region's 2-D boundary on it by
intersecting the boundary pixels' viewing rays with that surface. The disc surface of a head (flat,
domed or slightly concave) is a quadric height field over a plane; the rim band seen from the side
is a cylinder or cone (:mod:`sunkit.cloud.cylinder`).

All lengths are millimetres in the camera frame (x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sunkit.cloud.fastnp import cross3
from sunkit.cloud.robust import robust_scale, robust_scale_about_zero, tukey_weights
from sunkit.errors import MeasurementError

__all__ = ["HeightSurface", "fit_plane", "fit_height_surface", "orient_towards_camera", "frame_from_normal"]


def orient_towards_camera(normal: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Flip a unit normal so that it points from ``point`` towards the camera origin.

    Parameters
    ----------
    normal : (3,) float
        Unit normal, camera frame.
    point : (3,) float
        A point of the surface, mm.

    Returns
    -------
    (3,) float64
        ``normal`` or ``-normal``, whichever has ``normal . (-point) >= 0``.
    """
    n = np.asarray(normal, dtype=np.float64)
    return -n if float(np.dot(n, -np.asarray(point, dtype=np.float64))) < 0 else n


def frame_from_normal(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing a unit normal to a right-handed frame ``(e1, e2, n)``.

    Parameters
    ----------
    n : (3,) float64
        Unit normal, camera frame.

    Returns
    -------
    e1, e2 : (3,) float64
        Unit vectors perpendicular to ``n`` and to each other, ``e1`` near the camera x axis (the
        y axis when ``n`` is itself near x), ``e2 = n x e1``.
    """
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
        """Height ``h(s, t)`` along ``normal`` (mm) at plane coordinates ``s, t`` (mm, any shape)."""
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


def _frame_weights(z: np.ndarray, k: float, least: int) -> np.ndarray:
    """Weights (0 or 1) of the points that set the fit's frame: those within ``k`` robust scales of
    the median depth (all, when ``k`` is 0, the scale is 0 or fewer than ``least`` are left)."""
    w = np.ones(len(z))
    if k > 0:
        scale = robust_scale(z)
        near = np.abs(z - np.median(z)) <= k * scale
        if scale > 0 and np.count_nonzero(near) >= least:
            w = near.astype(np.float64)
    return w


def fit_height_surface(
    points: np.ndarray,
    *,
    degree: int = 2,
    iters: int = 5,
    tukey_c: float = 4.685,
    max_points: int = 20000,
    frame_trim_k: float = 0.0,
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
    frame_trim_k : float, keyword-only
        When > 0, the plane that sets the fit's frame (its normal, the height direction) is fitted
        to the points whose depth (camera z) lies within ``frame_trim_k`` robust scales
        (:func:`sunkit.cloud.robust.robust_scale`) of the median depth, when enough are left; every
        point still enters the reweighted fit. A few points far nearer or farther than the surface
        (a leaf or a neighbour that a mask spilled onto) then cannot turn the frame. 0 = every point
        sets the frame.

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
    c, n = _weighted_plane(p, _frame_weights(p[:, 2], frame_trim_k, need * 2))
    n = orient_towards_camera(n, c)
    e1, e2 = frame_from_normal(n)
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
        scale = robust_scale_about_zero(r[w > 0]) if np.any(w > 0) else robust_scale_about_zero(r)
        if scale <= 1e-9:
            break
        w = tukey_weights(r, tukey_c * scale)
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

