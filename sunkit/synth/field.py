"""Field scenes: neighbouring heads and a leaf in front of the target plant.

Profiles with a field scene (:attr:`sunkit.synth.profiles.Profile.field_scene`, the ``field``
profile) add what a capture in a sunflower field shows besides the target plant: neighbouring
plants with full heads (built by :func:`~sunkit.synth.head.build_head`, with their own stems)
behind, beside and in front of the target, some overlapping it in the image, and in a share of
the scenes a leaf in front of the target's disc. They are parts appended after
:data:`~sunkit.synth.scene.PART_NAMES` (:func:`field_part_names`), so the target's disc and band
keep geometry ids 0 and 1 and only the target is labelled; together they hide at most
``profile.max_hidden_frac`` of the target's disc outline (its boundary ring of ``N_SECTORS``
points) from any camera. World frame: z up, millimetres, the target's head centre at the origin.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sunkit.synth.camera import CameraPreset
from sunkit.synth.head import N_SECTORS, HeadParams, build_head, sample_head
from sunkit.synth.mesh import Part, frame_from_axis
from sunkit.synth.profiles import Profile
from sunkit.synth.scene import HEAD_PARTS, PART_NAMES, Plant, _head_stem, _leaf

__all__ = ["NeighbourHead", "FieldViews", "add_field_scene", "field_part_names", "outline_hidden", "OCCLUDER_PART"]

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


def add_field_scene(plant: Plant, field: FieldViews, profile: Profile) -> Plant:
    """``plant`` with a field scene's neighbouring heads and leaf in front appended to its parts.

    Parameters
    ----------
    plant : Plant
        The target plant (:func:`sunkit.synth.scene.build_plant`), world frame, mm.
    field : FieldViews
        The cameras and random stream of the field scene.
    profile : Profile
        A profile with ``field_scene``; without one, ``plant`` is returned unchanged.

    Returns
    -------
    Plant
        With :attr:`Plant.neighbours` and :attr:`Plant.occluder_view` set.
    """
    if not profile.field_scene:
        return plant
    extra, neighbours, occluder_view = _field_scene(field, plant.head, profile, plant.parts, plant.axis,
                                                    plant.ground_z_mm)
    return replace(plant, parts=plant.parts + extra, neighbours=tuple(neighbours), occluder_view=occluder_view)
