"""Analytic ray-cast scenes for the geometry tests (no test functions here).

A head is a flat disc face (circle of radius R in the plane t = 0 of its axis frame), a rim band
(cylinder of radius R for -T <= t <= 0) and a closed back (disc at t = -T); every pixel ray is
intersected exactly, so the truth is known to floating-point precision.
"""

from __future__ import annotations

import numpy as np

from sunkit.io import Capture, Intrinsics


def intrinsics(width: int = 320, height: int = 240, f: float = 300.0) -> Intrinsics:
    return Intrinsics(width=width, height=height, fx=f, fy=f, cx=(width - 1) / 2, cy=(height - 1) / 2)


def _rays(intr: Intrinsics) -> np.ndarray:
    u, v = np.meshgrid(np.arange(intr.width, dtype=float), np.arange(intr.height, dtype=float))
    return np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], -1).reshape(-1, 3)


def render_head(
    intr: Intrinsics,
    *,
    center: np.ndarray,
    axis: np.ndarray,
    radius_mm: float,
    thickness_mm: float,
    noise_mm: float = 0.0,
    rng: np.random.Generator | None = None,
) -> tuple[Capture, np.ndarray]:
    """Render a disc + band + back head; returns the capture and (2, H, W) label masks."""
    c = np.asarray(center, float)
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    d = _rays(intr)
    n = len(d)
    best = np.full(n, np.inf)
    label = np.full(n, -1)
    # caps: front (label 0) at t = 0, back (no label) at t = -T
    for t0, lab in ((0.0, 0), (-thickness_mm, -2)):
        p0 = c + t0 * a
        den = d @ a
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = (p0 @ a) / den
        x = lam[:, None] * d
        q = x - p0
        inside = (np.linalg.norm(q - np.outer(q @ a, a), axis=1) <= radius_mm) & (lam > 0)
        better = inside & (lam < best)
        best[better], label[better] = lam[better], lab
    # band: cylinder, both roots, within the t range
    dp = d - np.outer(d @ a, a)
    cp = c - (c @ a) * a
    A = np.einsum("ij,ij->i", dp, dp)
    B = -2 * dp @ cp
    C = cp @ cp - radius_mm**2
    disc = B * B - 4 * A * C
    ok = disc >= 0
    sq = np.sqrt(np.where(ok, disc, 0))
    for sgn in (-1, 1):
        lam = (-B + sgn * sq) / (2 * A)
        t = (lam[:, None] * d - c) @ a
        hit = ok & (lam > 0) & (t >= -thickness_mm) & (t <= 0) & (lam < best)
        best[hit], label[hit] = lam[hit], 1
    z = best.reshape(intr.height, intr.width)  # ray z component is 1: lam is the z depth
    if noise_mm and rng is not None:
        z = z + rng.normal(0, noise_mm, z.shape)
    depth = np.where(np.isfinite(z), np.clip(np.rint(z), 0, 65535), 0).astype(np.uint16)
    lab = label.reshape(intr.height, intr.width)
    masks = np.stack([lab == 0, lab == 1])
    color = np.zeros((intr.height, intr.width, 3), np.uint8)
    return Capture(color, depth, intr, plant_id="t", view=None), masks


def rotation(axis: np.ndarray, angle_deg: float) -> np.ndarray:
    """Rotation matrix about ``axis`` by ``angle_deg`` (Rodrigues)."""
    k = np.asarray(axis, float)
    k = k / np.linalg.norm(k)
    t = np.radians(angle_deg)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


#: the intrinsics of the analytic scenes of the measure tests (320 x 240, f = 300 px)
INTR = intrinsics(320, 240, 300.0)


def front_head(center=(0.0, 0.0, 600.0), axis=(0.0, 0.0, -1.0), r=100.0, noise=0.0, seed=0):
    """A head of radius ``r`` (mm) facing the camera along ``axis`` at ``center`` (mm), 30 mm thick."""
    return render_head(INTR, center=np.array(center), axis=np.array(axis), radius_mm=r, thickness_mm=30.0,
                       noise_mm=noise, rng=np.random.default_rng(seed))


def side_head(center=(0.0, 0.0, 900.0), towards_deg=12.0, r=100.0, t=30.0, roll_deg=0.0, noise=0.0, seed=0):
    """A head seen from the side: axis up (-y) turned ``towards_deg`` towards the camera, rolled ``roll_deg``."""
    axis = rotation([1, 0, 0], towards_deg) @ np.array([0.0, -1.0, 0.0])
    axis = rotation([0, 0, 1], roll_deg) @ axis
    return render_head(INTR, center=np.array(center), axis=axis, radius_mm=r, thickness_mm=t, noise_mm=noise,
                       rng=np.random.default_rng(seed))


def with_blob(cap: Capture, masks: np.ndarray, rows, cols, depth_units: int):
    """A copy with an extra surface-mask fragment at the given pixels and depth (sensor units)."""
    depth = cap.depth.copy()
    depth[rows, cols] = depth_units
    m = masks.copy()
    m[0, rows, cols] = True
    return Capture(cap.color, depth, cap.intrinsics, plant_id=cap.plant_id), m


def occluded_front(leaf_depth: int):
    """The 200 mm front disc at 600 mm with a leaf in front of its left 30 % (depth ``leaf_depth``, 0 = none)."""
    cap, masks = front_head()
    depth = cap.depth.copy()
    depth[depth == 0] = 1500  # a background behind the head
    xs = np.nonzero(masks[0].any(0))[0]
    cut = int(xs.min() + 0.3 * (xs.max() - xs.min()))
    leaf = np.zeros_like(masks[0])
    leaf[:, : cut + 1] = True
    leaf &= np.abs(np.arange(depth.shape[0]) - depth.shape[0] / 2)[:, None] < 90
    depth[leaf] = leaf_depth
    masks = masks.copy()
    masks[0] &= ~leaf
    return Capture(cap.color, depth, cap.intrinsics, plant_id="t", view=None), masks
