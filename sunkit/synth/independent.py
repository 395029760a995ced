"""A second, independent generator of RGB-D sunflower-head scenes, to test measurement beyond one generator.

It shares no code with the rest of :mod:`sunkit.synth` (other shapes, cameras and noise): a head is
a disc with a non-quadric dome (cosine profile) over an elliptical outline, a slightly barrel-shaped
and tapered rim band, a rounded back, flat two-segment petal quads that overlap the disc margin and
hang over the band, and triangular bracts over the lower band; a far background plane. Cameras
(:data:`CAMERAS`): Azure-Kinect-like 1024x768 (fx 505), ZED-like 1280x720 (fx 700) and a 640x480
(fx 600) sensor at 0.4-1.1 m. Depth noise: a time-of-flight model (noise linear in depth, mixed
pixels at edges) or a stereo model (noise quadratic in depth, spatially smoothed, foreground
fattening at edges), plus grazing-angle and random dropouts. Masks come from the ray-cast geometry
(pixel centres): class 0 = disc surface, class 1 = band; petals and bracts excluded.

Lengths in millimetres; the camera frame is x right, y down, z forward. The scenes live in memory
(:class:`Scene`); ``benchmarks/independent_scenes.py`` measures them and
``tests/test_measure_regression.py`` holds the measurement to its accuracy targets on them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from sunkit.io import Capture, Intrinsics

__all__ = ["CAMERAS", "Scene", "make_pair", "make_scene", "random_head"]

CAMERAS = {
    "kinect": (1024, 768, 505.0, "tof"),
    "zed": (1280, 720, 700.0, "stereo"),
    "d435": (640, 480, 600.0, "stereo"),
}
"""Camera name -> (width px, height px, focal length px, depth-noise model ``tof`` or ``stereo``)."""


@dataclass
class Scene:
    """One ray-cast capture with its exact masks and truth.

    Attributes
    ----------
    capture : sunkit.io.Capture
        Colour (H, W, 3) uint8, depth (H, W) uint16 in mm, intrinsics, view.
    masks : (2, H, W) bool
        Class 0 disc surface, class 1 band (disc edge), from the ray-cast geometry.
    diameter_mm, thickness_mm : float
        The head's true major diameter and band height, mm.
    view : str
        ``front`` or ``side``.
    camera : str
        A key of :data:`CAMERAS`.
    """

    capture: Capture
    masks: np.ndarray
    diameter_mm: float
    thickness_mm: float
    view: str
    camera: str


def _grid_mesh(P: np.ndarray, wrap: bool) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of a (n_u, n_v, 3) vertex grid (u wraps around when ``wrap``)."""
    nu, nv = P.shape[:2]
    idx = np.arange(nu * nv).reshape(nu, nv)
    us = np.arange(nu) if wrap else np.arange(nu - 1)
    a = idx[us, :-1]
    b = idx[(us + 1) % nu, :-1]
    c = idx[(us + 1) % nu, 1:]
    d = idx[us, 1:]
    tri = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return P.reshape(-1, 3), tri


def _head_parts(rng: np.random.Generator, a: float, b: float, T: float):
    phi = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    dome = rng.uniform(-0.03, 0.1) * a
    rho = np.linspace(0, 1, 40)
    rr, pp = np.meshgrid(rho, phi)  # (256, 40)
    disc = np.stack([a * rr * np.cos(pp), b * rr * np.sin(pp), dome * np.cos(np.pi / 2 * rr)], -1)
    bulge, taper = rng.uniform(0, 0.015), rng.uniform(0, 0.04)
    h = np.linspace(0, 1, 16)
    pp2, hh = np.meshgrid(phi, h, indexing="ij")
    sc = 1 + bulge * np.sin(np.pi * hh) - taper * hh
    band = np.stack([a * sc * np.cos(pp2), b * sc * np.sin(pp2), -T * hh], -1)
    depth = rng.uniform(0.2, 0.4) * a
    tt = np.linspace(0, 1, 12)
    pp3, t3 = np.meshgrid(phi, tt, indexing="ij")
    sc3 = (1 - taper) * np.cos(t3 * np.pi / 2) * 0.9 + 0.1
    back = np.stack([a * sc3 * np.cos(pp3), b * sc3 * np.sin(pp3), -T - depth * np.sin(t3 * np.pi / 2)], -1)
    parts = {"disc": _grid_mesh(disc, True), "band": _grid_mesh(band, True), "back": _grid_mesh(back, True)}
    # petals: two planar segments each, from inside the margin outwards, drooping over the band
    quads = []
    n_pet = int(rng.integers(14, 36))
    length = rng.uniform(0.15, 0.4) * 2 * a
    droop = np.radians(rng.uniform(0, 110))
    for k in range(n_pet):
        if rng.uniform() < 0.1:
            continue
        ang = 2 * np.pi * k / n_pet + rng.normal(0, 0.04)
        inset = rng.uniform(0, 10)
        er = np.array([np.cos(ang), np.sin(ang) * b / a, 0.0])
        er /= np.linalg.norm(er)
        et = np.array([-er[1], er[0], 0.0])
        base = np.array([a * np.cos(ang), b * np.sin(ang), 0.0]) - inset * er
        base[2] = 1.0 + max(dome, 0) * 0.05
        elev = np.radians(rng.uniform(-15, 20))
        w = rng.uniform(0.2, 0.35) * length
        d1 = np.cos(elev) * er + np.sin(elev) * np.array([0, 0, 1.0])
        mid = base + 0.45 * length * d1
        e2 = elev - droop * rng.uniform(0.6, 1.2)
        d2 = np.cos(e2) * er + np.sin(e2) * np.array([0, 0, 1.0])
        tip = mid + 0.55 * length * d2
        pts = [base - 0.12 * w * et, base + 0.12 * w * et, mid + 0.5 * w * et, mid - 0.5 * w * et,
               tip + 0.2 * w * et, tip - 0.2 * w * et]
        quads.append(np.array(pts))
    if quads:
        V = np.concatenate(quads)
        off = 6 * np.arange(len(quads))[:, None]
        F = np.concatenate([np.array([[0, 1, 2], [0, 2, 3], [3, 2, 4], [3, 4, 5]]) + o for o in off])
        parts["petals"] = (V, F)
    # bracts: triangles standing off the band, covering its lower part
    tris = []
    n_br = int(rng.integers(18, 40))
    for k in range(n_br):
        ang = 2 * np.pi * (k + rng.uniform(-0.3, 0.3)) / n_br
        cover = rng.uniform(0.05, 0.6) if rng.uniform() > 0.1 else rng.uniform(0.9, 1.1)
        gap = rng.uniform(1.0, 4.0)
        er = np.array([np.cos(ang), np.sin(ang) * b / a, 0.0])
        er /= np.linalg.norm(er)
        et = np.array([-er[1], er[0], 0.0])
        r0 = np.array([a * np.cos(ang), b * np.sin(ang), 0.0]) * (1 - taper)
        half = rng.uniform(0.3, 0.6) * np.pi * 2 * a / n_br
        p0 = r0 * 0.9 + np.array([0, 0, -T - 0.3 * depth]) + gap * er - half * et
        p1 = r0 * 0.9 + np.array([0, 0, -T - 0.3 * depth]) + gap * er + half * et
        p2 = r0 + np.array([0, 0, -T + cover * T]) + gap * er
        tris.append(np.array([p0, p1, p2]))
    V = np.concatenate(tris)
    parts["bracts"] = (V, np.arange(len(V)).reshape(-1, 3))
    return parts


def _rot_from_z(axis: np.ndarray) -> np.ndarray:
    z = axis / np.linalg.norm(axis)
    x = np.cross([0.0, 0.0, 1.0], z) if abs(z[2]) < 0.95 else np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], 1)


def _noise(z: np.ndarray, cos_inc: np.ndarray, model: str, rng: np.random.Generator) -> np.ndarray:
    valid = np.isfinite(z)
    zz = np.where(valid, z, 0.0)
    H, W = z.shape
    if model == "tof":
        sigma = 0.8 + 0.0015 * zz
        out = zz + sigma * rng.standard_normal((H, W))
        # mixed pixels: average of both sides at depth edges
        zmax = cv2.dilate(np.where(valid, zz, 5e3).astype(np.float32), np.ones((3, 3), np.uint8))
        zmin = cv2.erode(np.where(valid, zz, 5e3).astype(np.float32), np.ones((3, 3), np.uint8))
        edge = valid & ((zmax - zmin) > 30)
        mix = edge & (rng.uniform(size=(H, W)) < 0.7)
        out = np.where(mix, 0.5 * (zmax + zmin), out)
    else:
        sigma = 2.5e-6 * zz**2
        n = cv2.blur(rng.standard_normal((H, W)), (5, 5)) * 5 * 0.7 + rng.standard_normal((H, W)) * 0.7
        out = zz + sigma * n
        # edge fattening: the nearer surface bleeds 1 px over the farther one
        fat = cv2.erode(np.where(valid, out, 5e3).astype(np.float32), np.ones((3, 3), np.uint8))
        grow = valid & (out - fat > 30) & (rng.uniform(size=(H, W)) < 0.6)
        out = np.where(grow, fat, out)
    drop = (cos_inc < np.cos(np.radians(rng.uniform(74, 82)))) | (rng.uniform(size=(H, W)) < 0.01)
    ok = valid & ~drop
    return np.where(ok, np.clip(np.rint(out), 1, 65535), 0).astype(np.uint16)


def random_head(rng: np.random.Generator, diameter_mm: tuple[float, float] = (100.0, 300.0)) -> dict:
    """Draw a head: diameter ``U(*diameter_mm)``, axis ratio, band height, tilt and azimuth.

    Returns
    -------
    dict
        ``a``, ``b`` (semi-axes, mm), ``T`` (band height, mm), ``axis`` ((3,) unit vector, world frame)
        and ``seed`` (its petals and bracts), as :func:`make_scene` takes it.
    """
    d = rng.uniform(*diameter_mm)
    ratio = rng.uniform(0.92, 1.0)
    T = min(rng.uniform(10, 65), 0.45 * d)
    tilt = np.radians(rng.uniform(-60, 25))
    az = rng.uniform(0, 2 * np.pi)
    axis = np.array([np.cos(tilt) * np.cos(az), np.cos(tilt) * np.sin(az), np.sin(tilt)])
    return dict(a=d / 2, b=d / 2 * ratio, T=T, axis=axis, seed=int(rng.integers(1 << 30)))


def make_scene(
    rng: np.random.Generator,
    *,
    view: str,
    camera: str | None = None,
    diameter_mm: tuple[float, float] = (100.0, 300.0),
    distance_mm: tuple[float, float] = (400.0, 1100.0),
    head: dict | None = None,
) -> Scene:
    """Ray-cast one capture of a random head, or of a given one.

    Parameters
    ----------
    rng : numpy.random.Generator
        Draws the head (when ``head`` is None), the camera pose and the depth noise.
    view : {"front", "side"}, keyword-only
        Front: the camera within 30 degrees of the head axis; side: within 30 degrees of
        perpendicular to it.
    camera : str, keyword-only
        A key of :data:`CAMERAS` (default: drawn).
    diameter_mm : (2,) tuple of float, keyword-only
        Range of the drawn disc diameter, mm.
    distance_mm : (2,) tuple of float, keyword-only
        Range of the camera distance, mm (raised so that the head fits the image).
    head : dict, keyword-only
        A given head: ``a``, ``b`` (semi-axes, mm), ``T`` (band height, mm), ``axis`` ((3,) unit
        vector, world frame) and ``seed`` (its petals and bracts).

    Returns
    -------
    Scene
        The capture (depth in mm, ``depth_scale`` 0.001), its (2, H, W) bool masks and the truth.
    """
    import open3d as o3d  # heavy native library: loaded only when a scene is ray-cast

    camera = camera or str(rng.choice(list(CAMERAS)))
    W, H, f, model = CAMERAS[camera]
    if head is None:
        head = random_head(rng, diameter_mm)
    a, b, T, axis = head["a"], head["b"], head["T"], np.asarray(head["axis"], float)
    hr = np.random.default_rng(head["seed"])
    parts = _head_parts(hr, a, b, T)
    R_h = _rot_from_z(axis)  # head frame -> world (z up)
    # camera direction from the head
    perp = np.cross(axis, [0.0, 0.0, 1.0])
    perp = perp / np.linalg.norm(perp) if np.linalg.norm(perp) > 1e-6 else np.array([1.0, 0, 0])
    perp = np.cos(rng.uniform(0, 2 * np.pi)) * perp + np.sin(rng.uniform(-0.4, 0.4)) * np.cross(axis, perp)
    perp /= np.linalg.norm(perp)
    if view == "front":
        off = np.radians(rng.uniform(0, 30))
        u = np.cos(off) * axis + np.sin(off) * perp
    else:
        beta = np.radians(rng.uniform(0, 30))
        u = np.cos(beta) * perp + np.sin(beta) * axis
    dist = rng.uniform(*distance_mm)
    dist = max(dist, f * 2 * a * 1.15 / (0.9 * min(W, H)))
    C = u * dist
    z = -u
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0, 0])
    y = np.cross(z, x)
    roll = np.radians(rng.uniform(-10, 10))
    x, y = np.cos(roll) * x + np.sin(roll) * y, -np.sin(roll) * x + np.cos(roll) * y
    R_wc = np.stack([x, y, z], 1)
    cx, cy = (W - 1) / 2 + rng.uniform(-5, 5), (H - 1) / 2 + rng.uniform(-5, 5)
    scene = o3d.t.geometry.RaycastingScene()
    ids = {}
    for name, (V, F) in parts.items():
        Vw = V @ R_h.T
        ids[name] = scene.add_triangles(o3d.core.Tensor(Vw.astype(np.float32)), o3d.core.Tensor(F.astype(np.uint32)))
    # background plane far behind the head
    bg_c = -u * 1500.0
    e1, e2 = x * 5000, y * 5000
    Vb = np.array([bg_c - e1 - e2, bg_c + e1 - e2, bg_c + e1 + e2, bg_c - e1 + e2])
    scene.add_triangles(o3d.core.Tensor(Vb.astype(np.float32)), o3d.core.Tensor(np.array([[0, 1, 2], [0, 2, 3]], np.uint32)))
    uu, vv = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    dcam = np.stack([(uu - cx) / f, (vv - cy) / f, np.ones_like(uu)], -1).reshape(-1, 3)
    dw = dcam @ R_wc.T
    rays = np.concatenate([np.broadcast_to(C, dw.shape), dw], 1).astype(np.float32)
    out = scene.cast_rays(o3d.core.Tensor(rays))
    t = out["t_hit"].numpy().reshape(H, W).astype(np.float64)  # = z depth (ray z component 1)
    gid = out["geometry_ids"].numpy().reshape(H, W)
    nrm = out["primitive_normals"].numpy().reshape(H, W, 3)
    dn = dw.reshape(H, W, 3) / np.linalg.norm(dw.reshape(H, W, 3), axis=-1, keepdims=True)
    cos_inc = np.abs((nrm * dn).sum(-1))
    depth = _noise(np.where(np.isfinite(t), t, np.nan), cos_inc, model, rng)
    masks = np.stack([gid == ids["disc"], gid == ids["band"]])
    color = np.zeros((H, W, 3), np.uint8)
    color[masks[0]] = (90, 50, 20)
    color[masks[1]] = (70, 120, 30)
    intr = Intrinsics(width=W, height=H, fx=f, fy=f, cx=cx, cy=cy, depth_scale=0.001)
    cap = Capture(color, depth, intr, view=view)
    return Scene(cap, masks, 2 * a, T, view, camera)


def make_pair(rng: np.random.Generator, plant_id: str, *, camera: str | None = None) -> list[Scene]:
    """Front and side captures of one random head, seen by one camera.

    Parameters
    ----------
    rng : numpy.random.Generator
        Draws the head, then each view (:func:`make_scene`).
    plant_id : str
        Written into both captures.
    camera : str, keyword-only
        A key of :data:`CAMERAS` (default: drawn).

    Returns
    -------
    list of Scene
        ``[front, side]``.
    """
    head = random_head(rng, (100.0, 300.0))
    cam = camera or str(rng.choice(list(CAMERAS)))
    out = []
    for view in ("front", "side"):
        sc = make_scene(rng, view=view, camera=cam, head=head)
        sc.capture = replace(sc.capture, plant_id=plant_id)
        out.append(sc)
    return out
