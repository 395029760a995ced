"""The plant around the head (stem, leaves) and the background (ground, foliage, distractors).

World frame: z up, millimetres, head centre at the origin, so float32 ray casting keeps
sub-0.1 mm precision near the head.

Profiles with a field scene (:attr:`sunkit.synth.profiles.Profile.field_scene`, the ``field``
profile) add what a capture in a sunflower field shows besides the target plant: neighbouring
plants with full heads (built by :func:`~sunkit.synth.head.build_head`, with their own stems)
behind, beside and in front of the target, some overlapping it in the image, and in a share of
the scenes a leaf in front of the target's disc. They are parts appended after
:data:`PART_NAMES` (:func:`field_part_names`), so the target's disc and band keep geometry ids 0
and 1 and only the target is labelled; together they hide at most ``profile.max_hidden_frac`` of
the target's disc outline (its boundary ring of ``N_SECTORS`` points) from any camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sunkit.synth.camera import CameraPreset
from sunkit.synth.head import N_SECTORS, HeadParams, build_head, sample_head
from sunkit.synth.mesh import Part, frame_from_axis, grid_triangles
from sunkit.synth.profiles import Profile

__all__ = ["Plant", "NeighbourHead", "FieldViews", "head_axis", "build_plant", "outline_hidden", "field_part_names",
           "PART_NAMES", "HEAD_PARTS", "OCCLUDER_PART"]

# geometry order in the ray-casting scene (geometry id = index)
PART_NAMES = ("disc", "band", "back", "bracts", "petals", "stem", "leaves", "ground", "backdrop", "distractors")
#: the parts of one head, in :func:`~sunkit.synth.head.build_head` order (the first five of PART_NAMES)
HEAD_PARTS = PART_NAMES[:5]
#: name of the part holding the leaf a field scene places in front of the target
OCCLUDER_PART = "occluders"


def field_part_names(n_neighbours: int, occluder: bool) -> tuple[str, ...]:
    """Names of the parts a field scene appends after :data:`PART_NAMES`, in geometry order.

    Neighbour ``j`` (from 1) has the parts ``neighbour{j}_disc``, ``_band``, ``_back``, ``_bracts``,
    ``_petals`` and ``_stem``; the leaf in front of the target, when placed, is
    :data:`OCCLUDER_PART` (last).
    """
    names = tuple(f"neighbour{j}_{k}" for j in range(1, n_neighbours + 1) for k in (*HEAD_PARTS, "stem"))
    return names + ((OCCLUDER_PART,) if occluder else ())


@dataclass(frozen=True)
class NeighbourHead:
    """A neighbouring plant's head placed by a field scene (world frame, mm).

    Attributes
    ----------
    head : HeadParams
        Its generating values (drawn from the profile like the target's).
    first_part : int
        Index in :attr:`Plant.parts` of its disc; its band, back, bracts, petals and stem follow.
    centre_mm : ndarray, shape (3,)
        Centre of its disc outline.
    axis : ndarray, shape (3,)
        Unit head axis (out of its disc face).
    view : str
        The view it was placed for (``"front"`` or ``"side"``).
    near : bool
        Placed nearer that view's camera than the target.
    overlap : bool
        Placed to overlap the target in that view's image.
    """

    head: HeadParams
    first_part: int
    centre_mm: np.ndarray
    axis: np.ndarray
    view: str
    near: bool
    overlap: bool

    @property
    def part_ids(self) -> range:
        """Geometry ids of its head parts (disc, band, back, bracts, petals; the stem excluded)."""
        return range(self.first_part, self.first_part + len(HEAD_PARTS))


@dataclass(frozen=True)
class FieldViews:
    """The cameras a field scene is arranged for, and its own random stream.

    Attributes
    ----------
    rng : numpy.random.Generator
        Draws everything of the field scene (neighbours, the leaf in front), so the target plant,
        its cameras and its light are those of the same profile without the field scene.
    poses : list of ViewPose
        The plant's camera poses (:func:`sunkit.synth.camera.sample_view`), world frame.
    preset : CameraPreset
        The camera of those views.
    """

    rng: np.random.Generator
    poses: list
    preset: CameraPreset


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
    """A neighbouring plant without a visible head: a stem with a few leaves."""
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
                tilt_deg: float, ground_z_mm: float, camera_dirs: list[np.ndarray],
                field: FieldViews | None = None) -> Plant:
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
    field : FieldViews, optional
        The cameras and random stream of a field scene (profiles with ``field_scene``): the
        neighbouring heads and the leaf in front are appended to the parts
        (:func:`field_part_names`). None (or a profile without a field scene): none.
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
    if field is None or not profile.field_scene:
        return Plant(head, parts, R_hw, np.asarray(axis, float), float(tilt_deg), roll, float(ground_z_mm))
    extra, neighbours, occluder_view = _field_scene(field, head, profile, parts, np.asarray(axis, float),
                                                    float(ground_z_mm))
    return Plant(head, parts + extra, R_hw, np.asarray(axis, float), float(tilt_deg), roll, float(ground_z_mm),
                 tuple(neighbours), occluder_view)


# Field scene: neighbouring heads and a leaf in front of the target -------------------------------

_LEAF_GREEN = np.array([0.08, 0.20, 0.04])


def outline_hidden(camera_mm: np.ndarray, points_mm: np.ndarray, vertices: np.ndarray,
                   triangles: np.ndarray) -> np.ndarray:
    """Which points the triangles hide from a camera (world frame, mm).

    Parameters
    ----------
    camera_mm : ndarray, shape (3,)
        Camera centre.
    points_mm : ndarray, shape (N, 3)
        Points seen (e.g. the target's disc outline).
    vertices : ndarray, shape (V, 3)
    triangles : ndarray, shape (M, 3), int

    Returns
    -------
    ndarray, shape (N,), bool
        True where a triangle crosses the segment from the camera to the point (up to 0.5 % of
        its length before the point).
    """
    import open3d as o3d  # the ray caster the renderer uses

    if len(triangles) == 0:
        return np.zeros(len(points_mm), bool)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(triangles, np.uint32)))
    rays = np.empty((len(points_mm), 6), np.float32)
    rays[:, :3] = camera_mm
    rays[:, 3:] = np.asarray(points_mm, float) - camera_mm
    return scene.test_occlusions(o3d.core.Tensor(rays), tnear=0.0, tfar=0.995, nthreads=1).numpy().astype(bool)


def _inside_triangles_2d(points: np.ndarray, tri_xy: np.ndarray) -> np.ndarray:
    """Whether 2-D ``points`` (N, 2) lie inside any of the triangles ``tri_xy`` (M, 3, 2)."""
    a = tri_xy[:, 0]
    v0, v1 = tri_xy[:, 1] - a, tri_xy[:, 2] - a  # (M, 2)
    v2 = points[:, None, :] - a[None]  # (N, M, 2)
    d00 = np.einsum("md,md->m", v0, v0)
    d01 = np.einsum("md,md->m", v0, v1)
    d11 = np.einsum("md,md->m", v1, v1)
    d20 = np.einsum("nmd,md->nm", v2, v0)
    d21 = np.einsum("nmd,md->nm", v2, v1)
    den = d00 * d11 - d01 * d01
    ok = np.abs(den) > 1e-18
    den = np.where(ok, den, 1.0)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.any(ok & (v >= 0) & (w >= 0) & (v + w <= 1), axis=1)


def _merge(parts: list[Part]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of several parts as one mesh."""
    m = Part.concatenate("tmp", parts)
    return m.vertices, m.triangles


def _neighbour_head(rng: np.random.Generator, head: HeadParams, profile: Profile, field: FieldViews,
                    axis: np.ndarray, ground_z_mm: float, near: bool, placed: list, outline: np.ndarray,
                    hidden: list) -> tuple | None:
    """Place and build one neighbouring plant with a head; None when no try fits.

    The head is placed in the image of a randomly chosen camera: at the target's depth plus
    ``profile.neighbour_behind_mm`` (or nearer by ``profile.neighbour_near_mm`` when ``near``), its
    image centre beside the target's (mostly left or right, overlapping it with probability
    ``profile.neighbour_overlap_prob``). A try is rejected when the head's centre falls more than
    half its image radius outside that image, when the head comes within 500 mm of the ground, near
    a camera or another head, when its stem passes through the target head, or when
    it would raise the share of the target's outline hidden from any camera above
    ``profile.max_hidden_frac``. Returns the parts (head frame moved to world: disc, band, back,
    bracts, petals, stem), the :class:`NeighbourHead` (``first_part`` still 0), its bounding
    radius and the outline points it hides from each camera.
    """
    hp = sample_head(rng, profile)
    r_ext = hp.a_mm + hp.petal_length_mm  # bounding radius, petals included
    r_vis = hp.a_mm + 0.6 * hp.petal_length_mm  # typical radius of its silhouette
    t_vis = head.a_mm + 0.6 * head.petal_length_mm
    az_t = float(np.arctan2(axis[1], axis[0]))
    for _attempt in range(12):
        k = int(rng.integers(len(field.poses)))
        pose = field.poses[k]
        overlap = near or rng.uniform() < profile.neighbour_overlap_prob
        c_t = pose.R_wc.T @ (np.zeros(3) - pose.C)  # target centre in the camera frame
        z_t = float(c_t[2])
        z_n = z_t - rng.uniform(*profile.neighbour_near_mm) if near else z_t + rng.uniform(*profile.neighbour_behind_mm)
        # separation of the image centres, in normalised image coordinates (x / z)
        reach = t_vis / z_t + r_vis / max(z_n, 1.0)
        sep = reach * (rng.uniform(0.75, 1.1) if near else rng.uniform(0.55, 0.95) if overlap else rng.uniform(1.0, 1.7))
        psi = rng.normal(0.0, 0.35) + (np.pi if rng.uniform() < 0.5 else 0.0)  # mostly beside: rows of plants
        if z_n < max(250.0, r_ext + 100.0):
            continue
        xy = c_t[:2] / z_t + sep * np.array([np.cos(psi), np.sin(psi)])
        pre = field.preset
        u, v, r_px = pre.fx * xy[0] + pre.cx, pre.fy * xy[1] + pre.cy, pre.fx * r_vis / z_n
        if not (-0.5 * r_px <= u <= pre.width - 1 + 0.5 * r_px and -0.5 * r_px <= v <= pre.height - 1 + 0.5 * r_px):
            continue  # at least half of it in the image
        centre = pose.C + pose.R_wc @ np.array([xy[0] * z_n, xy[1] * z_n, z_n])
        if centre[2] < ground_z_mm + 500.0:
            continue
        if any(np.linalg.norm(centre - p.C) < r_ext + 150.0 for p in field.poses):
            continue
        if any(np.linalg.norm(centre - c) < 0.9 * (r_ext + r) for c, r in placed):
            continue
        # facing about the same way as the target (a field faces the sun), tilt from the profile
        tilt = np.radians(rng.uniform(*profile.tilt_deg))
        az = az_t + rng.normal(0.0, 0.5)
        ax = np.array([np.cos(tilt) * np.cos(az), np.cos(tilt) * np.sin(az), np.sin(tilt)])
        R_n = frame_from_axis(ax, np.radians(rng.uniform(0.0, 360.0)))
        parts = [p.transformed(R_n, centre) for p in build_head(hp, rng, profile)]
        green = np.clip(np.array([0.14, 0.26, 0.05]) * np.exp(rng.normal(0, 0.15, 3)), 0, 1)
        stem, path, r_stem = _head_stem(rng, hp, R_n, ax, ground_z_mm, green, centre)
        if np.min(np.linalg.norm(path, axis=1)) < head.a_mm + r_stem + 20.0:
            continue  # its stem would pass through the target head
        V, T = _merge(parts + [stem])
        new = [outline_hidden(p.C, outline, V, T) for p in field.poses]
        if any(np.mean(h | n) > profile.max_hidden_frac for h, n in zip(hidden, new, strict=True)):
            continue
        nb = NeighbourHead(hp, 0, centre, ax, pose.view, bool(near), bool(overlap))
        return parts + [stem], nb, r_ext, new
    return None


def _front_leaf(rng: np.random.Generator, head: HeadParams, profile: Profile, field: FieldViews,
                target_parts: list[Part], outline: np.ndarray, hidden: list) -> tuple | None:
    """A leaf in front of the target's disc rim in the image of one camera; None when no try fits.

    The leaf starts outside the target's outline (1.15 to 1.6 times its image radius in a random
    direction) and reaches in over the rim; its length is chosen (bisection) so that it hides
    about ``U(*profile.occluder_hidden_frac)`` of the outline, and no more of the disc's area, in
    that image. It is then scaled
    about that camera's centre, which leaves its image unchanged, until it lies wholly in front of
    the target head (15 to 120 mm). Returns the part, the view's index and the outline points it
    hides from each camera.
    """
    k = int(rng.integers(len(field.poses)))
    pose = field.poses[k]
    R, C = pose.R_wc, pose.C
    oc = (outline - C) @ R  # outline in the camera frame
    uv = oc[:, :2] / oc[:, 2:3]
    # points spread evenly over the disc face (rim plane): the leaf hides no more of its area either
    fill = (np.sqrt((np.arange(8) + 0.5) / 8)[:, None, None] * outline[None, ::2]).reshape(-1, 3)
    fc = (fill - C) @ R
    fuv = fc[:, :2] / fc[:, 2:3]
    c_t = (np.zeros(3) - C) @ R
    ct = c_t[:2] / c_t[2]
    z0 = float(c_t[2])
    z_front = float(min(((p.vertices - C) @ R[:, 2]).min() for p in target_parts))
    goal = float(rng.uniform(*profile.occluder_hidden_frac))
    for _attempt in range(6):
        theta = rng.uniform(0.0, 2.0 * np.pi)
        e = np.array([np.cos(theta), np.sin(theta)])
        rho = float(np.max((uv - ct) @ e))  # reach of the outline in that direction
        b = rng.uniform(1.15, 1.6)
        base = C + R @ np.array([*((ct + b * rho * e) * z0), z0])
        turn = theta + np.pi + rng.normal(0.0, 0.3)
        d_cam = np.array([np.cos(turn), np.sin(turn), rng.normal(0.0, 0.15)])
        side_cam = np.array([-np.sin(turn), np.cos(turn), 0.0]) * (1.0 if rng.uniform() < 0.5 else -1.0)
        ref = 100.0  # the blade is built once at this length (mm) and scaled
        unit = _leaf(rng, np.zeros(3), R @ d_cam, ref, _LEAF_GREEN, OCCLUDER_PART, side=R @ side_cam,
                     droop_scale=0.4)
        unit = Part(unit.name, unit.vertices / ref, unit.triangles, unit.colors, unit.uv, unit.material)

        def share(length: float, unit=unit, base=base) -> float:
            q = (base + length * unit.vertices - C) @ R
            tri = (q[:, :2] / np.maximum(q[:, 2:3], 1e-6))[unit.triangles]
            return max(float(np.mean(_inside_triangles_2d(uv, tri))), float(np.mean(_inside_triangles_2d(fuv, tri))))

        r_mm = rho * z0
        lo, hi = 0.5 * (b - 1.0) * r_mm, (b + 1.5) * r_mm
        if share(hi) < 0.5 * goal:
            continue  # this leaf curls away: it barely reaches the disc
        for _ in range(14):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if share(mid) < goal else (lo, mid)
        V = base + hi * unit.vertices
        z = (V - C) @ R[:, 2]
        s = min(1.0, (z_front - rng.uniform(15.0, 120.0)) / float(z.max()))
        if s * float(z.min()) < 150.0:
            continue  # the camera is too close to the head for a leaf in front
        V = C + s * (V - C)
        new = [outline_hidden(p.C, outline, V, unit.triangles) for p in field.poses]
        if not new[k].any() or any(np.mean(h | n) > profile.max_hidden_frac
                                   for h, n in zip(hidden, new, strict=True)):
            continue
        return Part(OCCLUDER_PART, V, unit.triangles, unit.colors, unit.uv, "leaf"), k, new
    return None


def _field_scene(field: FieldViews, head: HeadParams, profile: Profile, parts: list[Part], axis: np.ndarray,
                 ground_z_mm: float) -> tuple[list[Part], list[NeighbourHead], str | None]:
    """The parts a field scene appends after :data:`PART_NAMES`, its neighbours and occluder view.

    ``parts`` are the target plant's (world frame). Neighbours come first (each: disc, band, back,
    bracts, petals, stem, named as in :func:`field_part_names`), then the leaf in front; all draws
    come from ``field.rng``.
    """
    rng = field.rng
    target = parts[: len(HEAD_PARTS)]
    # the target's outline in world: the disc's boundary ring (its last N_SECTORS vertices)
    outline = target[0].vertices[-N_SECTORS:]
    hidden = [np.zeros(len(outline), bool) for _ in field.poses]
    placed = [(np.zeros(3), head.a_mm + head.petal_length_mm)]
    extra: list[Part] = []
    neighbours: list[NeighbourHead] = []
    n = int(rng.integers(profile.n_neighbour_heads[0], profile.n_neighbour_heads[1] + 1))
    for j in range(n):
        near = j == 0 and rng.uniform() < profile.neighbour_near_prob
        got = _neighbour_head(rng, head, profile, field, axis, ground_z_mm, near, placed, outline, hidden)
        if got is None:
            continue
        nb_parts, nb, r_ext, new = got
        idx = len(neighbours) + 1
        first = len(PART_NAMES) + len(extra)
        names = [f"neighbour{idx}_{k}" for k in (*HEAD_PARTS, "stem")]
        extra += [Part(nm, p.vertices, p.triangles, p.colors, p.uv, p.material) for nm, p in zip(names, nb_parts, strict=True)]
        neighbours.append(NeighbourHead(nb.head, first, nb.centre_mm, nb.axis, nb.view, nb.near, nb.overlap))
        placed.append((nb.centre_mm, r_ext))
        hidden = [h | m for h, m in zip(hidden, new, strict=True)]
    occluder_view = None
    if rng.uniform() < profile.occluder_prob:
        got = _front_leaf(rng, head, profile, field, target, outline, hidden)
        if got is not None:
            leaf, k, _new = got
            extra.append(leaf)
            occluder_view = field.poses[k].view
    return extra, neighbours, occluder_view
