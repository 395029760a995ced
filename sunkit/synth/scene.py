"""The plant around the head (stem, leaves) and the background (ground, foliage, distractors).

World frame: z up, millimetres, head centre at the origin, so float32 ray casting keeps
sub-0.1 mm precision near the head.

Profiles with a field scene add neighbouring heads and a leaf in front of the target after
:data:`PART_NAMES` (:mod:`sunkit.synth.field`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sunkit.synth.head import HeadParams, build_head
from sunkit.synth.mesh import Part, frame_from_axis, grid_triangles
from sunkit.synth.profiles import Profile

__all__ = ["Plant", "head_axis", "build_plant", "PART_NAMES", "HEAD_PARTS"]

# geometry order in the ray-casting scene (geometry id = index)
PART_NAMES = ("disc", "band", "back", "bracts", "petals", "stem", "leaves", "ground", "backdrop", "distractors")
#: the parts of one head, in :func:`~sunkit.synth.head.build_head` order (the first five of PART_NAMES)
HEAD_PARTS = PART_NAMES[:5]


@dataclass(frozen=True)
class Plant:
    """One plant in world coordinates.

    Attributes
    ----------
    head : HeadParams
    parts : list of Part
        In :data:`PART_NAMES` order (world mm).
    R_hw : ndarray, shape (3, 3)
        Head frame to world rotation (columns: major axis, minor axis, head axis).
    axis : ndarray, shape (3,)
        Unit head axis in world coordinates (out of the disc face).
    tilt_deg : float
        Elevation of the head axis above the horizon (negative: the head droops).
    roll_deg : float
        Rotation of the outline's major axis about the head axis.
    ground_z_mm : float
        Height of the ground plane.
    neighbours : tuple of NeighbourHead
        Neighbouring heads of a field scene (empty otherwise); their parts follow :data:`PART_NAMES`.
    occluder_view : str or None
        The view whose camera sees the leaf a field scene placed in front of the target's disc
        (its part is :data:`OCCLUDER_PART`); None when there is none.
    """

    head: HeadParams
    parts: list
    R_hw: np.ndarray
    axis: np.ndarray
    tilt_deg: float
    roll_deg: float
    ground_z_mm: float
    neighbours: tuple = ()
    occluder_view: str | None = None

    def part_index(self, name: str) -> int:
        """Geometry id of the part called ``name`` (ValueError when there is none)."""
        return [p.name for p in self.parts].index(name)


def head_axis(rng: np.random.Generator, profile: Profile) -> tuple[np.ndarray, float]:
    """Draw the head axis (unit, world) and its elevation in degrees."""
    tilt = float(rng.uniform(*profile.tilt_deg))
    az = float(rng.uniform(0.0, 2.0 * np.pi))
    t = np.radians(tilt)
    return np.array([np.cos(t) * np.cos(az), np.cos(t) * np.sin(az), np.sin(t)]), tilt


def _tube(points: np.ndarray, radius: np.ndarray, n_around: int, color: np.ndarray) -> Part:
    """A tube along a polyline ``points`` (n, 3) with per-point ``radius`` (n,)."""
    tang = np.gradient(points, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    ref = np.where(np.abs(tang[:, 2:3]) < 0.9, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    e1 = np.cross(tang, ref)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(tang, e1)
    ang = np.arange(n_around) * (2.0 * np.pi / n_around)
    ring = np.cos(ang)[None, :, None] * e1[:, None, :] + np.sin(ang)[None, :, None] * e2[:, None, :]
    verts = (points[:, None, :] + radius[:, None, None] * ring).reshape(-1, 3)
    # rows = points, columns = around; wrap around the columns
    n = len(points)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n_around), indexing="ij")
    a = i * n_around + j
    b = i * n_around + (j + 1) % n_around
    c = (i + 1) * n_around + (j + 1) % n_around
    d = (i + 1) * n_around + j
    tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    uv = np.stack([np.repeat(np.linspace(0, 1, n), n_around), np.tile(ang / (2 * np.pi), n)], 1)
    colors = np.broadcast_to(color.astype(np.float32), verts.shape).copy()
    return Part("stem", verts, tris, colors, uv.astype(np.float32), "stem")


def _bezier(p0, p1, p2, p3, n: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3


def _leaf(rng: np.random.Generator, base: np.ndarray, direction: np.ndarray, length: float,
          color: np.ndarray, name: str = "leaves", side: np.ndarray | None = None,
          droop_scale: float = 1.0) -> Part:
    """A heart-shaped, drooping, folded leaf blade starting at ``base`` towards ``direction``.

    The blade spans ``direction`` and ``side`` (unit, perpendicular to ``direction``); without
    ``side`` it is drawn near the horizontal. ``droop_scale`` scales the drawn droop of the blade
    along its length. For the same draws the vertices are ``base + length * shape`` (up to the
    1 mm floor of the blade's width).
    """
    n_s, n_t = 12, 7
    s = np.linspace(0.0, 1.0, n_s)
    d = direction / np.linalg.norm(direction)
    if side is None:
        side = np.cross(d, np.array([0.0, 0.0, 1.0]))
        if np.linalg.norm(side) < 1e-6:
            side = np.array([1.0, 0.0, 0.0])
        side /= np.linalg.norm(side)
        side = np.cos(rng.normal(0, 0.3)) * side + np.sin(rng.normal(0, 0.3)) * np.cross(side, d)
    side = side / np.linalg.norm(side)
    up = np.cross(side, d)
    droop = rng.uniform(0.2, 1.4) * droop_scale
    alpha = rng.uniform(-0.2, 0.5) - droop * s**1.5
    ds = length / (n_s - 1)
    fwd = np.concatenate([[0.0], np.cumsum(np.cos(alpha[:-1]) * ds)])
    rise = np.concatenate([[0.0], np.cumsum(np.sin(alpha[:-1]) * ds)])
    centre = base + fwd[:, None] * d + rise[:, None] * up
    width = length * rng.uniform(0.65, 0.95) * np.sin(np.pi * np.clip(s, 0.0, 1.0) ** 0.75) * (1.0 + 0.25 * (1 - s))
    width = np.maximum(width, 1.0)
    t = np.linspace(-1.0, 1.0, n_t)
    fold = rng.uniform(-0.25, 0.25)
    wave = rng.uniform(0.0, 0.05)
    off = (side[None, None, :] * (t[None, :, None] * width[:, None, None] / 2.0)
           + up[None, None, :] * ((fold * t[None, :, None] ** 2
                                   + wave * np.sin(7.0 * t[None, :, None] + 5 * s[:, None, None]))
                                  * width[:, None, None] / 2.0))
    verts = (centre[:, None, :] + off).reshape(-1, 3)
    uu, vv = np.meshgrid(s, t, indexing="ij")
    uv = np.stack([uu.ravel(), vv.ravel()], 1).astype(np.float32)
    col = np.clip(color * np.exp(rng.normal(0.0, 0.12, 3)), 0, 1).astype(np.float32)
    return Part(name, verts, grid_triangles(n_s, n_t), np.broadcast_to(col, verts.shape).copy(), uv, "leaf")


def _ground(rng: np.random.Generator, z: float) -> Part:
    n = 9
    xs = np.linspace(-6000.0, 6000.0, n)
    xx, yy = np.meshgrid(xs, xs, indexing="ij")
    zz = z + rng.normal(0.0, 25.0, xx.shape)
    verts = np.stack([xx, yy, zz], -1).reshape(-1, 3)
    soil = np.array([0.16, 0.11, 0.07]) * np.exp(rng.normal(0, 0.1, 3) + rng.normal(0, 0.25))
    colors = np.broadcast_to(np.clip(soil, 0, 1).astype(np.float32), verts.shape).copy()
    uv = verts[:, :2].astype(np.float32)
    return Part("ground", verts, grid_triangles(n, n), colors, uv, "ground")


def _smooth_periodic(rng: np.random.Generator, az: np.ndarray, n_terms: int = 6) -> np.ndarray:
    """A smooth random periodic function of azimuth with zero mean and unit-ish amplitude."""
    out = np.zeros_like(az)
    for k in range(1, n_terms + 1):
        out += rng.normal(0.0, 1.0 / k) * np.cos(k * az + rng.uniform(0, 2 * np.pi))
    return out / 1.5


def _backdrop(rng: np.random.Generator, z_ground: float) -> Part:
    """A ring of field foliage around the plant: a wall with a smooth, hilly top edge."""
    n_az, n_z = 180, 12
    radius = rng.uniform(1600.0, 4000.0)
    az = np.arange(n_az) * (2.0 * np.pi / n_az)
    top = rng.uniform(200.0, 1400.0) + 250.0 * _smooth_periodic(rng, az, 12)
    r_az = radius * (1.0 + 0.08 * _smooth_periodic(rng, az, 8))
    frac = np.linspace(0.0, 1.0, n_z)
    aa = np.repeat(az[:, None], n_z, 1)
    zz = z_ground + (top[:, None] - z_ground) * frac[None, :]
    # leafy bumps: small vertex jitter, larger towards the top edge
    rr = r_az[:, None] + rng.normal(0.0, 25.0, aa.shape) * (0.3 + frac[None, :])
    zz = zz + rng.normal(0.0, 15.0, aa.shape) * frac[None, :]
    verts = np.stack([rr * np.cos(aa), rr * np.sin(aa), zz], -1).reshape(-1, 3)
    green = np.array([0.07, 0.16, 0.04]) * np.exp(rng.normal(0, 0.25, 3))
    colors = np.broadcast_to(np.clip(green, 0, 1).astype(np.float32), verts.shape).copy()
    uv = np.zeros((len(verts), 2), np.float32)
    return Part("backdrop", verts, grid_triangles(n_az, n_z, wrap_u=True), colors, uv, "foliage")


def _neighbour(rng: np.random.Generator, foot: np.ndarray, height: float, color: np.ndarray) -> list[Part]:
    """A neighbouring plant without a visible head: a stem with a few leaves (neighbours with heads
    are a field scene's, :mod:`sunkit.synth.field`)."""
    top = foot + np.array([*rng.normal(0.0, 60.0, 2), height])
    path = _bezier(foot, foot + (top - foot) * 0.33, foot + (top - foot) * 0.66 + np.array([*rng.normal(0, 40, 2), 0]),
                   top, 10)
    r = rng.uniform(8.0, 16.0)
    stem = _tube(path, np.full(len(path), r), 8, color * 1.2)
    stem = Part("distractors", stem.vertices, stem.triangles, stem.colors, stem.uv, "leaf")
    parts = [stem]
    for _ in range(int(rng.integers(2, 5))):
        k = int(rng.integers(3, len(path)))
        az = rng.uniform(0, 2 * np.pi)
        d = np.array([np.cos(az), np.sin(az), rng.uniform(-0.2, 0.5)])
        parts.append(_leaf(rng, path[k] + r * d * np.array([1, 1, 0]), d, rng.uniform(150.0, 320.0), color,
                           "distractors"))
    return parts


def _head_stem(rng: np.random.Generator, head: HeadParams, R_hw: np.ndarray, axis: np.ndarray, ground_z_mm: float,
               color: np.ndarray, centre: np.ndarray | None = None) -> tuple[Part, np.ndarray, float]:
    """The stem of a head centred at ``centre`` (world mm; None: the origin): from the back of the
    head a neck along -axis, then down to the ground. Returns the tube, its path (28, 3) and radius."""
    attach = R_hw @ np.array([0.0, 0.0, -head.thickness_mm - head.back_depth_mm * 0.9])
    if centre is not None:
        attach = attach + centre
    r_stem = float(np.clip(head.diameter_mm * rng.uniform(0.05, 0.09), 8.0, 22.0))
    neck = attach - axis * rng.uniform(40.0, 120.0)
    foot = neck * np.array([1.0, 1.0, 0.0]) + np.array([*rng.normal(0.0, 80.0, 2), ground_z_mm])
    mid = neck + np.array([0.0, 0.0, -1.0]) * rng.uniform(150.0, 300.0)
    path = _bezier(attach, neck, mid, foot, 28)
    stem = _tube(path, np.full(len(path), r_stem) * np.linspace(1.0, 1.25, len(path)), 14, color)
    return stem, path, r_stem


def build_plant(rng: np.random.Generator, head: HeadParams, profile: Profile, *, axis: np.ndarray,
                tilt_deg: float, ground_z_mm: float, camera_dirs: list[np.ndarray]) -> Plant:
    """Assemble the plant and background in world coordinates.

    Parameters
    ----------
    rng : numpy.random.Generator
    head : HeadParams
    profile : Profile
    axis : ndarray, shape (3,)
        Unit head axis (world).
    tilt_deg : float
        Elevation of ``axis`` (recorded only).
    ground_z_mm : float
        Height of the ground (world z, negative).
    camera_dirs : list of ndarray (3,)
        Unit directions from the head centre to each camera; distractor leaves are placed
        behind the head with respect to all of them, so they never hide the head.

    A field scene's neighbours and leaf in front are added afterwards
    (:func:`sunkit.synth.field.add_field_scene`).
    """
    roll = float(rng.uniform(0.0, 360.0))
    R_hw = frame_from_axis(axis, np.radians(roll))
    head_parts = [p.transformed(R_hw, np.zeros(3)) for p in build_head(head, rng, profile)]
    stem_green = np.clip(np.array([0.14, 0.26, 0.05]) * np.exp(rng.normal(0, 0.15, 3)), 0, 1)
    stem, path, r_stem = _head_stem(rng, head, R_hw, axis, ground_z_mm, stem_green)
    # leaves along the stem below the head
    n_leaves = int(rng.integers(profile.n_leaves[0], profile.n_leaves[1] + 1))
    leaves = []
    leaf_green = np.array([0.08, 0.20, 0.04])
    low = np.flatnonzero(path[:, 2] < -(head.diameter_mm / 2.0 + 220.0))
    low = low if len(low) > 3 else np.arange(len(path) - 4, len(path))
    for _ in range(n_leaves):
        k = int(rng.choice(low[:-1]))
        az = rng.uniform(0, 2 * np.pi)
        direction = np.array([np.cos(az), np.sin(az), rng.uniform(-0.2, 0.6)])
        base = path[k] + r_stem * np.array([np.cos(az), np.sin(az), 0.0])
        leaves.append(_leaf(rng, base, direction, rng.uniform(130.0, 300.0), leaf_green))
    # neighbouring plants and loose leaves behind the head w.r.t. every camera (never hiding it)
    distractors = []
    n_d = int(rng.integers(profile.n_distractor_leaves[0], profile.n_distractor_leaves[1] + 1))
    away = -np.sum(camera_dirs, axis=0)
    away = away / max(np.linalg.norm(away), 1e-9)

    def behind() -> np.ndarray:
        v = away
        for _try in range(20):
            v = away + rng.normal(0.0, 0.6, 3)
            v /= np.linalg.norm(v)
            if all(v @ c < -0.2 for c in camera_dirs):
                break
        return v

    for _ in range(n_d):
        pos = behind() * rng.uniform(350.0, 1400.0)
        pos[2] = max(pos[2], ground_z_mm + 200.0)
        az = rng.uniform(0, 2 * np.pi)
        d = np.array([np.cos(az), np.sin(az), rng.uniform(-0.3, 0.5)])
        distractors.append(_leaf(rng, pos, d, rng.uniform(150.0, 350.0), leaf_green, "distractors"))
    for _ in range(int(rng.integers(0, 5))):
        v = behind()
        v[2] = 0.0
        foot = v / max(np.linalg.norm(v), 1e-9) * rng.uniform(600.0, 1500.0)
        foot[2] = ground_z_mm
        distractors += _neighbour(rng, foot, -ground_z_mm + rng.uniform(-400.0, 200.0), leaf_green)
    if not distractors:  # keep the geometry order fixed: a tiny leaf under the ground
        distractors.append(_leaf(rng, np.array([0.0, 0.0, ground_z_mm - 500.0]), np.array([1.0, 0, 0]), 10.0,
                                 leaf_green, "distractors"))
    parts = head_parts + [
        stem,
        Part.concatenate("leaves", leaves, "leaf") if leaves else _leaf(
            rng, np.array([0.0, 0.0, ground_z_mm - 500.0]), np.array([1.0, 0, 0]), 10.0, leaf_green),
        _ground(rng, ground_z_mm),
        _backdrop(rng, ground_z_mm),
        Part.concatenate("distractors", distractors, "leaf"),
    ]
    parts = [Part(n, p.vertices, p.triangles, p.colors, p.uv, p.material) for n, p in zip(PART_NAMES, parts, strict=True)]
    return Plant(head, parts, R_hw, np.asarray(axis, float), float(tilt_deg), roll, float(ground_z_mm))
