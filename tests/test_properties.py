"""Property tests (hypothesis) of the geometry over random shapes and noise.

The property everywhere: a geometry function either returns finite numbers of the documented
shape, or raises a *clear* sunkit error (:class:`~sunkit.errors.SunkitError`: ``MeasurementError``
for "cannot measure", ``ValidationError`` for impossible arguments). Anything else (an
``IndexError`` from an empty array, a ``LinAlgError``, a silent NaN) is a bug that would cost a
batch run its row with an "unexpected" error or, worse, a wrong number.

Runs are derandomised (the same examples every run) and small, so the file takes seconds.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from sunkit.cloud import (
    back_project,
    denoise,
    depth_inliers,
    fit_height_surface,
    fit_plane,
    standardize_pose,
    voxel_downsample,
)
from sunkit.errors import MeasurementError, SunkitError
from sunkit.io import Intrinsics

sys.path.insert(0, str(Path(__file__).parent))
import batch_helpers as bh  # noqa: E402

SETTINGS = settings(
    max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


# --------------------------------------------------------------------------------------- shapes
def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


@st.composite
def clouds(draw, min_points: int = 0, max_points: int = 400):
    """Random (N, 3) mm clouds: discs, bands, spheres, lines, single points, with noise and outliers."""
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(min_points, max_points))
    shape = draw(st.sampled_from(["disc", "band", "sphere", "line", "point", "blob"]))
    noise_mm = draw(st.sampled_from([0.0, 0.1, 1.0, 5.0]))
    outlier_frac = draw(st.sampled_from([0.0, 0.05, 0.3]))
    size_mm = draw(st.floats(1.0, 300.0))
    rng = np.random.default_rng(seed)
    if shape == "disc":
        r = size_mm * np.sqrt(rng.uniform(size=n))
        a = rng.uniform(0, 2 * np.pi, n)
        p = np.column_stack([r * np.cos(a), r * np.sin(a), np.zeros(n)])
    elif shape == "band":
        a = rng.uniform(-1.2, 1.2, n)
        p = np.column_stack([size_mm * np.sin(a), rng.uniform(-15, 15, n), size_mm * (1 - np.cos(a))])
    elif shape == "sphere":
        v = rng.normal(size=(n, 3))
        p = size_mm * v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
    elif shape == "line":
        p = np.outer(rng.uniform(-size_mm, size_mm, n), [1.0, 0.3, 0.1])
    elif shape == "point":
        p = np.zeros((n, 3))
    else:
        p = rng.normal(scale=size_mm, size=(n, 3))
    p = p @ _rotation(rng).T + np.array([0.0, 0.0, draw(st.floats(300.0, 1500.0))])
    p = p + rng.normal(scale=noise_mm, size=p.shape) if noise_mm else p
    k = int(outlier_frac * n)
    if k:
        p[rng.choice(n, k, replace=False)] += rng.normal(scale=200.0, size=(k, 3))
    return p


def _intrinsics(width: int = 64, height: int = 48, f: float = 60.0) -> Intrinsics:
    return Intrinsics(width=width, height=height, fx=f, fy=f * 1.01, cx=width / 2 - 0.3, cy=height / 2 + 0.2)


@st.composite
def depth_and_mask(draw):
    """(48, 64) depth images in mm with holes, NaN, steps and noise, and a random mask."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    h, w = 48, 64
    kind = draw(st.sampled_from(["flat", "slope", "steps", "zeros", "noise"]))
    base = draw(st.floats(100.0, 3000.0))
    v, u = np.mgrid[0:h, 0:w].astype(float)
    if kind == "flat":
        depth = np.full((h, w), base)
    elif kind == "slope":
        depth = base + 3.0 * u - 2.0 * v
    elif kind == "steps":
        depth = base + 200.0 * (u > w / 2) + 50 * (v > h / 3)
    elif kind == "zeros":
        depth = np.zeros((h, w))
    else:
        depth = base + rng.normal(scale=50.0, size=(h, w))
    holes = rng.uniform(size=(h, w)) < draw(st.sampled_from([0.0, 0.1, 0.6]))
    depth = np.where(holes, 0.0, depth)
    if draw(st.booleans()):
        depth[rng.uniform(size=(h, w)) < 0.05] = np.nan
    mask_kind = draw(st.sampled_from(["disc", "random", "empty", "full", "line"]))
    if mask_kind == "disc":
        mask = (u - rng.uniform(0, w)) ** 2 + (v - rng.uniform(0, h)) ** 2 < rng.uniform(1, 30) ** 2
    elif mask_kind == "random":
        mask = rng.uniform(size=(h, w)) < 0.5
    elif mask_kind == "empty":
        mask = np.zeros((h, w), bool)
    elif mask_kind == "full":
        mask = np.ones((h, w), bool)
    else:
        mask = np.zeros((h, w), bool)
        mask[int(rng.integers(0, h)), :] = True
    return depth, mask


def _finite(*arrays) -> bool:
    return all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays)


# ------------------------------------------------------------------------------- back-projection
@SETTINGS
@given(depth_and_mask(), st.integers(0, 3), st.sampled_from([None, 5.0, 50.0]))
def test_back_project_points_finite_and_inside_mask(dm, erode_px, flying_mm):
    depth, mask = dm
    intr = _intrinsics()
    pts, pix = back_project(depth, mask, intr, erode_px=erode_px, flying_mm=flying_mm, return_pixels=True)
    assert pts.shape == (len(pix), 3) and pts.dtype == np.float64
    assert _finite(pts)
    assert len(pts) <= int(mask.sum())
    assert np.all(mask[pix[:, 0], pix[:, 1]])
    assert np.all(pts[:, 2] > 0)
    # re-projection lands on the source pixel centre
    u = pts[:, 0] / pts[:, 2] * intr.fx + intr.cx
    v = pts[:, 1] / pts[:, 2] * intr.fy + intr.cy
    np.testing.assert_allclose(np.column_stack([v, u]), pix, atol=1e-6)


@SETTINGS
@given(depth_and_mask(), st.sampled_from([3, 5]), st.integers(0, 3))
def test_depth_inliers_subset_of_mask(dm, window_px, erode_px):
    depth, mask = dm
    keep = depth_inliers(depth, mask, window_px=window_px, erode_px=erode_px)
    assert keep.shape == mask.shape and keep.dtype == bool
    assert not np.any(keep & ~mask)
    assert _finite(depth[keep])


# -------------------------------------------------------------------------------------- denoise
@SETTINGS
@given(clouds(), st.sampled_from([0.5, 2.0, 20.0]))
def test_voxel_downsample_indices_valid_and_deterministic(points, voxel_mm):
    idx = voxel_downsample(points, voxel_mm=voxel_mm)
    assert idx.dtype == np.int64
    assert np.all(np.diff(idx) > 0) and (len(idx) == 0 or (idx[0] >= 0 and idx[-1] < len(points)))
    assert (len(idx) > 0) == (len(points) > 0)
    np.testing.assert_array_equal(idx, voxel_downsample(points, voxel_mm=voxel_mm))


@SETTINGS
@given(
    clouds(),
    st.sampled_from([None, 2.0]),
    st.sampled_from([None, 5, 20]),
    st.sampled_from([None, 10.0]),
    st.sampled_from([None, 15.0]),
)
def test_denoise_returns_a_finite_subset(points, voxel_mm, sor_k, radius_mm, cluster_mm):
    res = denoise(points, voxel_mm=voxel_mm, sor_k=sor_k, radius_mm=radius_mm, cluster_mm=cluster_mm)
    assert res.points.shape == (len(res.indices), 3)
    assert _finite(res.points)
    np.testing.assert_array_equal(res.points, points[res.indices])
    assert len(np.unique(res.indices)) == len(res.indices)
    again = denoise(points, voxel_mm=voxel_mm, sor_k=sor_k, radius_mm=radius_mm, cluster_mm=cluster_mm)
    np.testing.assert_array_equal(res.indices, again.indices)


# ------------------------------------------------------------------------------------------ pose
@SETTINGS
@given(clouds(min_points=0, max_points=300))
def test_standardize_pose_proper_rotation_or_clear_error(points):
    try:
        pose = standardize_pose(points)
    except MeasurementError:
        assert len(points) < 3
        return
    r = pose.rotation
    assert _finite(r, pose.center, pose.variances, pose.points)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.diff(pose.variances) <= 1e-9 * max(1.0, pose.variances[0]))
    assert np.all(pose.variances >= 0)
    np.testing.assert_allclose(pose.to_camera(pose.points), points, atol=1e-6 * max(1.0, np.abs(points).max()))


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.floats(20.0, 200.0), st.floats(0.0, 2.0))
def test_standardize_pose_variances_invariant_to_rigid_motion(seed, radius_mm, noise_mm):
    rng = np.random.default_rng(seed)
    n = 500
    r = radius_mm * np.sqrt(rng.uniform(size=n))
    a = rng.uniform(0, 2 * np.pi, n)
    disc = np.column_stack([r * np.cos(a), r * np.sin(a), rng.normal(scale=noise_mm + 1e-3, size=n)])
    moved = disc @ _rotation(rng).T + rng.uniform(-200, 200, 3) + [0, 0, 800]
    base = standardize_pose(disc + [0, 0, 800]).variances
    np.testing.assert_allclose(standardize_pose(moved).variances, base, rtol=1e-7, atol=1e-7)


# --------------------------------------------------------------------------------- surface fits
@SETTINGS
@given(clouds(min_points=0, max_points=300), st.sampled_from([1, 2]))
def test_fit_height_surface_finite_or_clear_error(points, degree):
    try:
        surf = fit_height_surface(points, degree=degree) if degree == 2 else fit_plane(points)
    except SunkitError:
        return
    assert _finite(surf.origin, surf.e1, surf.e2, surf.normal, surf.coeffs, surf.scale_mm)
    assert np.linalg.norm(surf.normal) == pytest.approx(1.0, abs=1e-9)
    assert np.dot(surf.normal, -surf.origin) >= -1e-9  # towards the camera
    assert _finite(surf.residuals(points))


# ---------------------------------------------------------------------------- diameter, rim
@st.composite
def outlines(draw):
    """3-D disc outlines (mm): circles, ellipses, dented and noisy, or degenerate, rotated in space."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(0, 400))
    kind = draw(st.sampled_from(["circle", "ellipse", "dented", "collinear", "point"]))
    r = draw(st.floats(20.0, 200.0))
    t = np.sort(rng.uniform(0, 2 * np.pi, n))
    if kind == "circle":
        xy = r * np.column_stack([np.cos(t), np.sin(t)])
    elif kind == "ellipse":
        xy = np.column_stack([r * np.cos(t), draw(st.floats(0.3, 1.0)) * r * np.sin(t)])
    elif kind == "dented":
        rad = r * np.where(np.abs(np.sin(3 * t)) > 0.9, 0.7, 1.0)
        xy = rad[:, None] * np.column_stack([np.cos(t), np.sin(t)])
    elif kind == "collinear":
        xy = np.column_stack([np.linspace(-r, r, n), np.zeros(n)])
    else:
        xy = np.zeros((n, 2))
    xy = xy + rng.normal(scale=draw(st.sampled_from([0.0, 0.3, 3.0])), size=xy.shape)
    p = np.column_stack([xy, np.zeros(n)]) @ _rotation(rng).T + [0.0, 0.0, draw(st.floats(300.0, 1200.0))]
    return p


@SETTINGS
@given(outlines(), st.sampled_from(["ellipse", "hull", "circle"]))
def test_measure_diameter_finite_positive_or_clear_error(points, method):
    from sunkit.measure import measure_diameter

    try:
        res = measure_diameter(points, method=method)
    except SunkitError as exc:
        event(f"raised {type(exc).__name__}")
        return
    event("measured")
    values = [res.diameter_mm, res.hull_diameter_mm, res.circle_diameter_mm, res.ellipse_major_mm, res.ellipse_minor_mm]
    assert _finite(values), res
    assert res.diameter_mm > 0
    assert res.ellipse_major_mm >= res.ellipse_minor_mm >= 0
    # no estimate exceeds twice the largest distance from the centroid (the outline's own size)
    size = 2 * np.linalg.norm(points - points.mean(0), axis=1).max()
    assert res.hull_diameter_mm <= size + 1e-6


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.floats(30.0, 150.0), st.floats(0.0, 1.0))
def test_measure_diameter_invariant_to_rigid_motion(seed, radius_mm, noise_mm):
    from sunkit.measure import measure_diameter

    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    ring = np.column_stack([radius_mm * np.cos(t), radius_mm * np.sin(t), np.zeros_like(t)])
    ring += rng.normal(scale=noise_mm, size=ring.shape)
    base = measure_diameter(ring + [0, 0, 600])
    moved = measure_diameter(ring @ _rotation(rng).T + rng.uniform(-100, 100, 3) + [0, 0, 600])
    assert moved.hull_diameter_mm == pytest.approx(base.hull_diameter_mm, rel=1e-6)
    assert moved.diameter_mm == pytest.approx(base.diameter_mm, rel=1e-3)


@settings(SETTINGS, max_examples=25)
@given(
    st.integers(0, 2**32 - 1),
    st.floats(30.0, 150.0),
    st.floats(5.0, 60.0),
    st.floats(0.0, 2.0),
    st.floats(0.2, 1.4),
)
def test_fit_cylinder_and_thickness_finite_or_clear_error(seed, radius_mm, height_mm, noise_mm, half_arc_rad):
    """Partial cylinder bands (axis across the view) with noise: finite fits and thickness, or a reason."""
    from sunkit.cloud import fit_cylinder
    from sunkit.measure import measure_thickness

    rng = np.random.default_rng(seed)
    n = 800
    a = rng.uniform(-half_arc_rad, half_arc_rad, n)
    x = rng.uniform(-height_mm / 2, height_mm / 2, n)
    tilt = _rotation(rng) if rng.uniform() < 0.5 else np.eye(3)  # half the bands turned at random
    offset = np.array([0.0, 0.0, 600.0 + radius_mm])
    band = np.column_stack([x, radius_mm * np.sin(a), -radius_mm * np.cos(a)]) @ tilt.T
    band = band + offset + rng.normal(scale=noise_mm, size=band.shape)
    edge_a = np.linspace(-half_arc_rad, half_arc_rad, 200)
    edges = np.concatenate(
        [
            np.column_stack([np.full_like(edge_a, s * height_mm / 2), radius_mm * np.sin(edge_a), -radius_mm * np.cos(edge_a)])
            for s in (-1, 1)
        ]
    ) @ tilt.T + offset
    try:
        cyl = fit_cylinder(band)
    except SunkitError as exc:
        event(f"fit_cylinder raised {type(exc).__name__}")
        return
    assert _finite(cyl.point, cyl.axis, cyl.radius_mm, cyl.scale_mm)
    assert np.linalg.norm(cyl.axis) == pytest.approx(1.0, abs=1e-9)
    assert cyl.radius_mm > 0
    try:
        res = measure_thickness(edges, cyl, band_points=band)
    except SunkitError as exc:
        event(f"measure_thickness raised {type(exc).__name__}")
        return
    event("thickness measured")
    assert _finite(res.thickness_mm, res.extent_mm)
    assert res.thickness_mm >= 0


# ------------------------------------------------------------------------------- whole view
@pytest.mark.parametrize("view", ["front", "side"])
@settings(SETTINGS, max_examples=30)
@given(
    st.floats(60.0, 110.0),
    st.floats(15.0, 40.0),
    st.floats(380.0, 700.0),
    st.floats(0.0, 6.0),
    st.floats(0.0, 0.5),
    st.integers(0, 2**32 - 1),
)
def test_measure_view_finite_or_clear_failure(view, diameter_mm, thickness_mm, distance_mm, noise_mm, hole_frac, seed):
    """Rendered discs and bands with depth noise and holes: a finite measurement or a reason."""
    measure = pytest.importorskip("sunkit.measure")
    from sunkit.io import Capture

    rng = np.random.default_rng(seed)
    if view == "front":
        capture, masks = bh.render_front(diameter_mm, distance_mm)
    else:
        capture, masks = bh.render_side(diameter_mm, thickness_mm, distance_mm)
    depth = capture.depth.astype(float) + rng.normal(scale=noise_mm, size=capture.depth.shape)
    depth[rng.uniform(size=depth.shape) < hole_frac] = 0
    noisy = Capture(capture.color, np.clip(depth, 0, 65535).astype(np.uint16), capture.intrinsics, plant_id="x", view=view)
    try:
        result = measure.measure_view(noisy, masks, view=view)
    except SunkitError as exc:
        event(f"raised {type(exc).__name__}")
        return
    event(f"{view} {result.status}")
    if result.status != "ok":
        assert result.error
        return
    trait = result.diameter_mm if view == "front" else result.thickness_mm
    if view == "side" and "thickness_withheld" in result.flags:
        # too few band points for a thickness: the view still gives its diameter, and says so
        assert np.isnan(trait) and np.isfinite(result.diameter_mm)
        return
    assert np.isfinite(trait)
    assert result.n_points > 0
    if "implausible" not in result.flags:  # an unflagged ok row carries a real size
        assert trait > 0
