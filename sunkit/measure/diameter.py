"""Disc diameter from the 3-D boundary of the disc surface.

The boundary is projected onto the disc's principal plane and measured three ways: the maximum
boundary diameter (convex hull), a least-squares circle, and an ellipse fitted to the *outer*
boundary. Petals and bracts that lie over the disc margin dent the visible boundary inwards; the
ellipse fit ignores points that lie well inside it (dents), so it recovers the outline under
partial occlusion, and its major axis is the maximum diameter of an elliptical disc.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from sunkit.cloud.height_surface import frame_from_normal
from sunkit.cloud.robust import robust_scale
from sunkit.errors import MeasurementError
from sunkit.measure.geometry import Circle3D, Ellipse3D
from sunkit.measure.results import DiameterResult

_ARC_BINS = 72  # 5 degree sectors of the visible-arc share

__all__ = [
    "measure_diameter", "fit_circle", "fit_ellipse", "hull_diameter", "outer_envelope", "plane_coordinates",
    "plane_frame",
]


def plane_coordinates(points: np.ndarray, normal: np.ndarray | None = None) -> np.ndarray:
    """(N, 2) coordinates of 3-D points in a plane through their centroid.

    Parameters
    ----------
    points : (N, 3) float
        Millimetres.
    normal : (3,) float or None
        Plane normal; None = the least-variance PCA axis of the points.
    """
    c, e1, e2, _ = plane_frame(points, normal)
    q = np.asarray(points, dtype=np.float64) - c
    return np.column_stack([q @ e1, q @ e2])


def plane_frame(points: np.ndarray, normal: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """The frame of :func:`plane_coordinates`: the points' centroid and a right-handed ``(e1, e2, n)``.

    Parameters
    ----------
    points : (N, 3) float
        Millimetres, camera frame.
    normal : (3,) float or None
        Plane normal; None = the least-variance PCA axis of the points.

    Returns
    -------
    centre : (3,) float64
        Centroid of the points, mm (the origin of the plane coordinates).
    e1, e2, n : (3,) float64
        Unit vectors: the plane coordinates' axes and the unit normal.
    """
    p = np.asarray(points, dtype=np.float64)
    c = p.mean(0)
    if normal is None:
        q = p - c
        _, vecs = np.linalg.eigh(q.T @ q)
        n = vecs[:, 0]
    else:
        n = np.asarray(normal, dtype=np.float64)
        n = n / np.linalg.norm(n)
    e1, e2 = frame_from_normal(n)
    return c, e1, e2, n


def hull_diameter(xy: np.ndarray) -> float:
    """Maximum distance between two of the (N, 2) points (via their convex hull), same unit."""
    xy = np.asarray(xy, dtype=np.float64)
    if len(xy) < 2:
        return float("nan")
    try:
        v = xy[ConvexHull(xy).vertices]
    except QhullError:
        v = xy
    d2 = ((v[:, None, :] - v[None, :, :]) ** 2).sum(-1)
    return float(np.sqrt(d2.max()))


def fit_circle(xy: np.ndarray, w: np.ndarray | None = None) -> tuple[float, float, float]:
    """Algebraic (Kasa) circle fit; returns (cx, cy, radius) in the unit of ``xy``."""
    xy = np.asarray(xy, dtype=np.float64)
    w = np.ones(len(xy)) if w is None else np.asarray(w, dtype=np.float64)
    x, y = xy[:, 0], xy[:, 1]
    A = np.column_stack([x, y, np.ones_like(x)]) * w[:, None]
    b = (x * x + y * y) * w
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    cx, cy = sol[0] / 2, sol[1] / 2
    r = np.sqrt(max(sol[2] + cx * cx + cy * cy, 0.0))
    return float(cx), float(cy), float(r)


def _ellipse_radius(theta: np.ndarray, a: float, b: float, phi: float) -> np.ndarray:
    psi = theta - phi
    return a * b / np.sqrt((b * np.cos(psi)) ** 2 + (a * np.sin(psi)) ** 2)


def _ellipse_resid(x: np.ndarray, xy: np.ndarray) -> np.ndarray:
    cx, cy, a, b, phi = x
    d = xy - (cx, cy)
    return np.hypot(d[:, 0], d[:, 1]) - _ellipse_radius(np.arctan2(d[:, 1], d[:, 0]), a, b, phi)


def outer_envelope(xy: np.ndarray, *, tol: float) -> np.ndarray:
    """(N,) bool: points within ``tol`` of the boundary of their convex hull.

    Occluders dent a visible outline inwards; the hull bridges the dents, so the points near the
    hull boundary are those on the unoccluded outline.
    """
    xy = np.asarray(xy, dtype=np.float64)
    try:
        eq = ConvexHull(xy).equations  # n . x + off <= 0 inside
    except QhullError:
        return np.ones(len(xy), dtype=bool)
    depth = -(xy @ eq[:, :2].T + eq[:, 2])  # distance inside each supporting line
    return depth.min(axis=1) <= tol


def _direct_ellipse(xy: np.ndarray, w: np.ndarray) -> np.ndarray | None:
    """Weighted direct least-squares ellipse (Fitzgibbon; Halir-Flusser's stable form).

    Returns (cx, cy, a, b, phi) with a >= b, or None for a degenerate set.
    """
    c = np.average(xy, axis=0, weights=w)
    sc = float(np.sqrt(np.average(((xy - c) ** 2).sum(1), weights=w))) or 1.0
    x, y = ((xy - c) / sc).T
    sw = np.sqrt(w)
    D1 = np.column_stack([x * x, x * y, y * y]) * sw[:, None]
    D2 = np.column_stack([x, y, np.ones_like(x)]) * sw[:, None]
    S1, S2, S3 = D1.T @ D1, D1.T @ D2, D2.T @ D2
    try:
        T = -np.linalg.solve(S3, S2.T)
    except np.linalg.LinAlgError:
        return None
    M = S1 + S2 @ T
    M = np.array([M[2] / 2.0, -M[1], M[0] / 2.0])
    vals, vecs = np.linalg.eig(M)
    vecs = np.real(vecs)
    cond = 4 * vecs[0] * vecs[2] - vecs[1] ** 2
    ok = np.flatnonzero(cond > 0)
    if len(ok) == 0:
        return None
    a1 = vecs[:, ok[0]]
    A, B, C = a1
    Dq, E, F = T @ a1
    den = B * B - 4 * A * C
    if abs(den) < 1e-15:
        return None
    x0 = (2 * C * Dq - B * E) / den
    y0 = (2 * A * E - B * Dq) / den
    Fc = A * x0 * x0 + B * x0 * y0 + C * y0 * y0 + Dq * x0 + E * y0 + F
    lam, ev = np.linalg.eigh(np.array([[A, B / 2], [B / 2, C]]))
    ax2 = -Fc / lam
    if np.any(ax2 <= 0):
        return None
    semi = np.sqrt(ax2)  # along ev[:, 0], ev[:, 1]
    k = int(np.argmax(semi))
    phi = float(np.arctan2(ev[1, k], ev[0, k]))
    return np.array([x0 * sc + c[0], y0 * sc + c[1], semi.max() * sc, semi.min() * sc, phi])


def _consensus_support(xy: np.ndarray, tol: float, trials: int, seed: int = 0) -> np.ndarray | None:
    """(N,) float 0/1: the points within ``tol`` of the ellipse through six of the points that has
    the most such points (a deterministic RANSAC); None when no sample gives an ellipse."""
    cand = np.arange(len(xy))
    if len(cand) < 6:
        return None
    rng = np.random.default_rng(seed)
    score_idx = cand[:: max(1, len(cand) // 800)]  # the support is counted on an even subset
    best, best_n = None, -1
    for _ in range(trials):
        pick = rng.choice(cand, size=6, replace=False)
        x = _direct_ellipse(xy[pick], np.ones(6))
        if x is None or not np.all(np.isfinite(x)):
            continue
        n = int(np.count_nonzero(np.abs(_ellipse_resid(x, xy[score_idx])) < tol))
        if n > best_n:
            best, best_n = x, n
    if best is None:
        return None
    return (np.abs(_ellipse_resid(best, xy)) < tol).astype(float)


def fit_ellipse(
    xy: np.ndarray,
    *,
    envelope_tol: float | None = None,
    inner_k: float = 3.0,
    outer_k: float = 6.0,
    min_scale: float = 0.15,
    iters: int = 4,
    max_points: int = 3000,
    consensus_tol: float | None = None,
    consensus_trials: int = 600,
) -> tuple[np.ndarray, np.ndarray]:
    """Ellipse fitted to the outer envelope of boundary points.

    The points near the convex hull (within ``envelope_tol``) start a direct least-squares fit
    (Fitzgibbon); then points more than ``inner_k`` robust scales of the radial residual inside the
    ellipse (occlusion dents) or ``outer_k`` outside (spurious) are dropped and the fit repeated.
    With ``consensus_tol`` the start is instead the largest set of points, envelope or not, that one
    ellipse passes within ``consensus_tol`` of (six-point samples, a seeded RANSAC), so that a
    protrusion of the outline (a mask that runs into the head's own petals) does not pull the fit
    outwards; the points then re-enter by their residual alone, those outside the ellipse held to
    ``inner_k`` like the dents.

    Parameters
    ----------
    xy : (N, 2) float
        Boundary points in a plane (mm), any order.
    envelope_tol : float or None, keyword-only
        Distance from the hull that still counts as outline (about one pixel, mm); None = start
        from all points.
    inner_k, outer_k : float, keyword-only
        Robust-scale thresholds of the rejection steps.
    min_scale : float, keyword-only
        Floor of the robust residual scale, mm (boundary quantisation).
    iters : int, keyword-only
    max_points : int, keyword-only
        Deterministic subsampling for speed.
    consensus_tol : float or None, keyword-only
        Distance from an ellipse that counts as on it for the consensus start (mm; a pixel or
        two); None = start from the whole envelope.
    consensus_trials : int, keyword-only
        Six-point samples of the consensus start.

    Returns
    -------
    params : (5,) float64
        (cx, cy, a, b, phi) with ``a >= b`` semi-axes (mm) and the major axis at angle ``phi`` (rad).
    weights : (N,) float64
        Final 0/1 weight of each input point (1 = on the outer outline).

    Raises
    ------
    MeasurementError
        Fewer than 8 points or no ellipse through them.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if len(xy) < 8:
        raise MeasurementError(f"ellipse fit needs at least 8 boundary points, got {len(xy)}")
    step = int(np.ceil(len(xy) / max_points))
    sub = xy[::step]
    if consensus_tol:
        # a protrusion spans the hull and hides the outline's true arc inside it: every point is a
        # candidate (occlusion dents come in already left out, by depth, through ``visible``)
        env = np.ones(len(sub))
        support = _consensus_support(sub, consensus_tol, consensus_trials)
        w = support if support is not None and support.sum() >= 8 else env
    else:
        env = outer_envelope(sub, tol=envelope_tol).astype(float) if envelope_tol else np.ones(len(sub))
        if env.sum() < 8:
            env = np.ones(len(sub))
        w = env.copy()
    # with a consensus start, a point outside the ellipse is held to the dents' threshold: the
    # protrusions it was started against must not re-enter
    out_k = inner_k if consensus_tol else outer_k
    x = None
    for _ in range(max(1, iters)):
        x_new = _direct_ellipse(sub, w)
        if x_new is None:
            break
        x = x_new
        r = _ellipse_resid(x, sub)
        s = max(robust_scale(r[w > 0]), min_scale)
        w_new = ((r > -inner_k * s) & (r < out_k * s)).astype(float)
        if envelope_tol:
            w_new *= env  # only outline points on the outer envelope: dents never re-enter
        if np.count_nonzero(w_new) < 8 or np.array_equal(w_new, w):
            break
        w = w_new
    if x is None:
        raise MeasurementError("ellipse fit: no ellipse through the boundary points (degenerate outline)")
    cx, cy, a, b, phi = x
    phi = (phi + np.pi / 2) % np.pi - np.pi / 2
    if not np.all(np.isfinite([cx, cy, a, b, phi])):
        raise MeasurementError("ellipse fit did not converge")
    params = np.array([cx, cy, a, b, phi])
    r_all = _ellipse_resid(params, xy)
    s = max(robust_scale(r_all[r_all > -inner_k * max(robust_scale(r_all), min_scale)]), min_scale)
    w_all = ((r_all > -inner_k * s) & (r_all < out_k * s)).astype(float)
    return params, w_all


def measure_diameter(
    boundary_points: np.ndarray,
    *,
    normal: np.ndarray | None = None,
    method: str = "ellipse",
    inner_k: float = 3.0,
    envelope_tol_mm: float | None = None,
    visible: np.ndarray | None = None,
    ellipse_min_visible: float = 0.0,
    consensus_tol_mm: float | None = None,
) -> DiameterResult:
    """Diameter of a disc from its 3-D boundary points.

    Parameters
    ----------
    boundary_points : (N, 3) float
        Points on the disc's outline (mm, camera frame), e.g. the boundary contour intersected with
        the fitted disc surface; dents from occluders are allowed.
    normal : (3,) float or None, keyword-only
        Disc normal (projection plane); None = PCA of the points.
    method : {"ellipse", "hull", "circle"}, keyword-only
        Which estimate is returned as ``diameter_mm`` (all are reported).
    inner_k : float, keyword-only
        Dent threshold of the ellipse fit, in robust scales.
    envelope_tol_mm : float or None, keyword-only
        Points within this distance of the boundary's convex hull start the ellipse fit (about one
        pixel at the disc's distance); None = all points.
    visible : (N,) bool or None, keyword-only
        Which boundary points are the disc's own outline; the others (hidden by a nearer surface,
        :func:`sunkit.measure.outline.outline_occlusion_points`) are left out of the ellipse and
        circle fits, so that these go through the visible arc only. The hull diameter and the
        hull guard use every point. None = all visible.
    ellipse_min_visible : float, keyword-only
        With ``method="ellipse"`` and ``visible`` given: when the visible arc (the share of the
        directions around the fitted centre, in 5 degree sectors, that visible points cover) is
        below this, the circle fitted to the visible arc gives ``diameter_mm`` (a short arc fixes
        an ellipse's major axis poorly, a circle's diameter better); ``circle_fallback`` is then
        True. 0 = never.
    consensus_tol_mm : float or None, keyword-only
        The ellipse fit's consensus start (:func:`fit_ellipse`'s ``consensus_tol``); the hull guard
        then takes the hull of the points within that distance of the fitted ellipse, not of every
        point, since a protrusion widens the whole outline's hull. None = off.

    Returns
    -------
    DiameterResult
        The estimates (mm), the fit's RMS radial residual on the outer outline, and the fitted
        ellipse and circle in the camera frame (``ellipse``, ``circle``, ``on_ellipse`` per input
        point that is finite; hidden points are never on it).

    Raises
    ------
    MeasurementError
        Fewer than 8 boundary points or a failed fit.
    """
    p = np.asarray(boundary_points, dtype=np.float64).reshape(-1, 3)
    finite = np.all(np.isfinite(p), axis=1)
    vis = np.ones(len(p), dtype=bool) if visible is None else np.asarray(visible, dtype=bool).reshape(-1)
    if len(vis) != len(p):
        raise MeasurementError(f"measure_diameter: visible has {len(vis)} entries for {len(p)} boundary points")
    p, vis = p[finite], vis[finite]
    if len(p) < 8:
        raise MeasurementError(f"diameter needs at least 8 boundary points, got {len(p)}")
    if int(vis.sum()) < 8:
        raise MeasurementError(f"diameter needs at least 8 visible boundary points, got {int(vis.sum())}")
    centre, e1, e2, n = plane_frame(p[vis], normal)
    q = p - centre
    xy_all = np.column_stack([q @ e1, q @ e2])  # plane_coordinates(p, normal)
    xy = xy_all[vis]
    vis_share = float(vis.mean())
    hull = hull_diameter(xy_all)
    (cx, cy, a, b, phi), w = fit_ellipse(xy, inner_k=inner_k, envelope_tol=envelope_tol_mm,
                                         consensus_tol=consensus_tol_mm)
    ccx, ccy, rc = fit_circle(xy, w if w.sum() >= 3 else None)
    on_vis = w > 0
    on = np.zeros(len(p), dtype=bool)
    on[vis] = on_vis
    resid = _ellipse_resid(np.array([cx, cy, a, b, phi]), xy[on_vis])
    fit_scale = float(np.sqrt(np.mean(resid**2))) if len(resid) else float("nan")
    # the share of the directions around the fitted centre that the visible outline covers
    bins = np.floor((np.arctan2(xy[:, 1] - cy, xy[:, 0] - cx) + np.pi) / (2 * np.pi) * _ARC_BINS).astype(int)
    arc = float(np.unique(np.clip(bins, 0, _ARC_BINS - 1)).size) / _ARC_BINS
    major = 2 * a
    circle_fallback = method == "ellipse" and visible is not None and arc < ellipse_min_visible
    if circle_fallback:
        major = 2 * rc
        resid = np.hypot(xy[on_vis, 0] - ccx, xy[on_vis, 1] - ccy) - rc
        fit_scale = float(np.sqrt(np.mean(resid**2))) if len(resid) else float("nan")
    guarded = False
    # a visible arc shorter than half the outline spans a chord, not the diameter: the guard's upper
    # bound widens by the chord's ratio to the diameter of a circle through that arc
    guard_hull = hull
    if consensus_tol_mm:
        near = np.abs(_ellipse_resid(np.array([cx, cy, a, b, phi]), xy)) < consensus_tol_mm
        if int(near.sum()) >= 3:
            guard_hull = hull_diameter(xy[near])
    upper = 1.2 * guard_hull / float(np.sin(np.pi * min(max(arc, 0.05), 0.5)))
    if envelope_tol_mm and not (guard_hull - 2 * envelope_tol_mm <= major <= upper):
        # an ellipse well inside the outline's hull (drawn in by dents) or far beyond it (an unstable
        # fit to a short arc) is not trusted: the hull, less the half pixel its extreme boundary
        # points gain on each side, takes its place
        major = guard_hull - envelope_tol_mm
        guarded = True
    choice = {"ellipse": major, "hull": hull, "circle": 2 * rc}
    if method not in choice:
        raise MeasurementError(f"measure_diameter: method must be one of {sorted(choice)}, got {method!r}")
    ellipse = Ellipse3D(centre + cx * e1 + cy * e2, n, np.cos(phi) * e1 + np.sin(phi) * e2, 2 * a, 2 * b)
    circle = Circle3D(centre + ccx * e1 + ccy * e2, n, 2 * rc)
    return DiameterResult(
        diameter_mm=float(choice[method]),
        hull_diameter_mm=hull,
        circle_diameter_mm=float(2 * rc),
        ellipse_major_mm=float(2 * a),
        ellipse_minor_mm=float(2 * b),
        ellipse_angle_deg=float(np.degrees(phi)),
        outer_fraction=float(w.mean()),
        n_boundary=len(p),
        method=method,
        fit_rms_mm=fit_scale,
        n_fit=int(on.sum()),
        hull_guard=guarded,
        circle_fallback=circle_fallback,
        visible_fraction=vis_share,
        visible_arc=arc,
        ellipse=ellipse,
        circle=circle,
        on_ellipse=on,
    )
