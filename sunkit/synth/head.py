"""Procedural sunflower head in its own frame (millimetres).

Head frame: origin at the centre of the disc outline, +z out of the disc face (towards a front
camera), x along the major axis of the elliptical outline. The parts:

- ``disc``: the floret-covered face, a domed (or slightly concave) cap over the ellipse with
  semi-axes ``a >= b`` whose boundary lies exactly in the plane z = 0;
- ``band``: the lateral rim band of the receptacle, from z = 0 down to z = -thickness (its axial
  height is the rim thickness), slightly tapered towards the back;
- ``back``: the curved back of the receptacle down to the stem;
- ``bracts``: green phyllaries on the back that lie against the band and cover its lower part
  (a few cover the whole height and cut the band into fragments);
- ``petals``: ray florets starting on the disc margin, with droop, curl and twist.

Ground truth: ``diameter_mm = 2 a`` (the maximum diameter of the disc outline) and
``thickness_mm`` (the band height). Both are rounded to 0.01 mm before the mesh is built, so the
written truth is exactly the generating value.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from sunkit.synth.mesh import Part, grid_triangles
from sunkit.synth.profiles import Profile

__all__ = ["HeadParams", "sample_head", "build_head", "N_SECTORS"]

N_SECTORS = 144  # around the outline; divisible by 4 so the axes' end points are vertices
N_RINGS = 26
GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


@dataclass(frozen=True)
class HeadParams:
    """Generating values of one head (mm, degrees, linear RGB in [0, 1])."""

    diameter_mm: float
    axis_ratio: float
    thickness_mm: float
    dome_mm: float
    band_taper: float
    back_depth_mm: float
    floret_spacing_mm: float
    n_petals: int
    petal_length_mm: float
    petal_width_mm: float
    petal_elevation_deg: float
    petal_droop_deg: float
    petal_curl: float
    petal_inset_mm: float
    n_bracts: int
    bract_gap_mm: float
    disc_color: tuple[float, float, float]
    centre_color: tuple[float, float, float]
    petal_color: tuple[float, float, float]
    band_color: tuple[float, float, float]
    bract_color: tuple[float, float, float]
    pollen_radius: float  # normalised radius of the ring of open (pollen-covered) florets

    @property
    def a_mm(self) -> float:
        """Semi-major axis of the disc outline (mm)."""
        return self.diameter_mm / 2.0

    @property
    def b_mm(self) -> float:
        """Semi-minor axis of the disc outline (mm)."""
        return self.diameter_mm / 2.0 * self.axis_ratio

    def to_dict(self) -> dict:
        """Plain dict of the parameters."""
        return asdict(self)


def _u(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(r[0], r[1]))


def _jitter_color(rng: np.random.Generator, base: tuple[float, float, float], sd: float) -> tuple:
    c = np.clip(np.asarray(base) * np.exp(rng.normal(0.0, sd, 3)), 0.0, 1.0)
    return tuple(float(round(x, 4)) for x in c)


def sample_head(rng: np.random.Generator, profile: Profile) -> HeadParams:
    """Draw the parameters of one head from ``profile``.

    The rim thickness is only loosely coupled to the diameter
    (``profile.thickness_diameter_coupling``) and capped at ``max_thickness_frac * diameter``.
    """
    d_lo, d_hi = profile.diameter_mm
    diameter = round(_u(rng, profile.diameter_mm), 2)
    t_lo, t_hi = profile.thickness_mm
    k = profile.thickness_diameter_coupling
    frac = k * (diameter - d_lo) / (d_hi - d_lo) + (1.0 - k) * rng.uniform() + rng.normal(0.0, 0.04)
    thickness = t_lo + (t_hi - t_lo) * float(np.clip(frac, 0.0, 1.0))
    thickness = round(min(thickness, profile.max_thickness_frac * diameter), 2)
    a = diameter / 2.0
    length = _u(rng, profile.petal_length_frac) * diameter
    return HeadParams(
        diameter_mm=diameter,
        axis_ratio=round(_u(rng, profile.axis_ratio), 4),
        thickness_mm=thickness,
        dome_mm=round(_u(rng, profile.dome_frac) * a, 2),
        band_taper=_u(rng, profile.band_taper),
        back_depth_mm=_u(rng, profile.back_depth_frac) * a,
        floret_spacing_mm=_u(rng, profile.floret_spacing_mm) * (0.8 + 0.4 * diameter / 300.0),
        n_petals=int(rng.integers(profile.n_petals[0], profile.n_petals[1] + 1)),
        petal_length_mm=length,
        petal_width_mm=_u(rng, profile.petal_width_frac) * length,
        petal_elevation_deg=_u(rng, profile.petal_elevation_deg),
        petal_droop_deg=_u(rng, profile.petal_droop_deg),
        petal_curl=_u(rng, profile.petal_curl),
        petal_inset_mm=_u(rng, profile.petal_inset_mm),
        n_bracts=int(rng.integers(profile.n_bracts[0], profile.n_bracts[1] + 1)),
        bract_gap_mm=_u(rng, profile.bract_gap_mm),
        disc_color=_jitter_color(rng, (0.10, 0.055, 0.025), 0.25),
        centre_color=_jitter_color(rng, (0.20, 0.22, 0.06), 0.25),
        petal_color=_jitter_color(rng, (0.85, 0.52, 0.03), 0.12),
        band_color=_jitter_color(rng, (0.30, 0.36, 0.08), 0.2),
        bract_color=_jitter_color(rng, (0.10, 0.22, 0.04), 0.2),
        pollen_radius=_u(rng, (0.35, 0.85)),
    )


def _disc(p: HeadParams) -> Part:
    """Domed cap over the ellipse; boundary ring exactly at z = 0 (vertex 0 is the centre)."""
    a, b = p.a_mm, p.b_mm
    rho = 1.0 - (1.0 - np.linspace(0.0, 1.0, N_RINGS + 1)[1:]) ** 1.4  # denser towards the edge
    phi = np.arange(N_SECTORS) * (2.0 * np.pi / N_SECTORS)
    rr, pp = np.meshgrid(rho, phi, indexing="ij")  # [rings, sectors]
    x = a * rr * np.cos(pp)
    y = b * rr * np.sin(pp)
    z = p.dome_mm * (1.0 - rr**2)
    z[-1] = 0.0  # the outline is exactly in the rim plane
    ring = np.stack([x, y, z], -1).reshape(-1, 3)
    verts = np.concatenate([[[0.0, 0.0, p.dome_mm]], ring])
    # fan around the centre, then quads between rings (vertex index = 1 + ring * S + sector)
    s = np.arange(N_SECTORS)
    fan = np.stack([np.zeros(N_SECTORS, np.int64), 1 + s, 1 + (s + 1) % N_SECTORS], 1)
    quads = grid_triangles(N_SECTORS, N_RINGS, wrap_u=True)  # grid indexed [sector, ring]
    # grid_triangles indexes i * n_v + j with i = sector, j = ring: remap to 1 + ring * S + sector
    sec, rng_ = np.divmod(quads, N_RINGS)
    quads = 1 + rng_ * N_SECTORS + sec
    tris = np.concatenate([fan, quads])
    uv = verts[:, :2].astype(np.float32)  # head-frame x, y in mm (floret texture)
    colors = np.broadcast_to(np.asarray(p.disc_color, np.float32), verts.shape).copy()
    return Part("disc", verts, tris, colors, uv, "disc")


def disc_outline(p: HeadParams) -> np.ndarray:
    """The disc outline as generated (the disc mesh's boundary ring), shape (N_SECTORS, 3), mm."""
    phi = np.arange(N_SECTORS) * (2.0 * np.pi / N_SECTORS)
    return np.stack([p.a_mm * np.cos(phi), p.b_mm * np.sin(phi), np.zeros_like(phi)], 1)


def _band(p: HeadParams) -> Part:
    """Lateral rim band from z = 0 to z = -thickness (rows = heights, columns = sectors)."""
    n_z = 7
    h = np.linspace(0.0, 1.0, n_z)
    phi = np.arange(N_SECTORS) * (2.0 * np.pi / N_SECTORS)
    hh, pp = np.meshgrid(h, phi, indexing="ij")
    scale = 1.0 - p.band_taper * hh
    verts = np.stack(
        [p.a_mm * scale * np.cos(pp), p.b_mm * scale * np.sin(pp), -p.thickness_mm * hh], -1
    ).reshape(-1, 3)
    verts[:N_SECTORS, 2] = 0.0
    verts[-N_SECTORS:, 2] = -p.thickness_mm
    tris = grid_triangles(N_SECTORS, n_z, wrap_u=True)
    sec, row = np.divmod(tris, n_z)
    tris = row * N_SECTORS + sec
    uv = np.stack([pp.ravel() / (2 * np.pi), hh.ravel()], 1).astype(np.float32)
    colors = np.broadcast_to(np.asarray(p.band_color, np.float32), verts.shape).copy()
    return Part("band", verts, tris, colors, uv, "band")


def back_profile(p: HeadParams, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radius scale (fraction of the outline) and z (mm) of the back surface at parameter t in [0, 1]."""
    stem_frac = 0.12
    ang = t * (np.pi / 2.0)
    scale = stem_frac + (1.0 - p.band_taper - stem_frac) * np.cos(ang)
    z = -p.thickness_mm - p.back_depth_mm * np.sin(ang)
    return scale, z


def _back(p: HeadParams) -> Part:
    n_t = 9
    t = np.linspace(0.0, 1.0, n_t)
    scale, z = back_profile(p, t)
    phi = np.arange(N_SECTORS) * (2.0 * np.pi / N_SECTORS)
    ss, pp = np.meshgrid(scale, phi, indexing="ij")
    zz = np.broadcast_to(z[:, None], ss.shape)
    verts = np.stack([p.a_mm * ss * np.cos(pp), p.b_mm * ss * np.sin(pp), zz], -1).reshape(-1, 3)
    tris = grid_triangles(N_SECTORS, n_t, wrap_u=True)
    sec, row = np.divmod(tris, n_t)
    tris = row * N_SECTORS + sec
    uv = np.stack([pp.ravel() / (2 * np.pi), np.repeat(t, N_SECTORS)], 1).astype(np.float32)
    colors = np.broadcast_to(np.asarray(p.band_color, np.float32) * 0.85, verts.shape).copy()
    return Part("back", verts, tris, colors, uv, "band")


def _ellipse_point_normal(p: HeadParams, phi: np.ndarray, scale: np.ndarray | float = 1.0):
    """Point (x, y) on the scaled outline at parameter phi and its outward unit normal (x, y)."""
    a, b = p.a_mm * scale, p.b_mm * scale
    pt = np.stack([a * np.cos(phi), b * np.sin(phi)], -1)
    nrm = np.stack([b * np.cos(phi), a * np.sin(phi)], -1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    return pt, nrm


def _sheet(centre: np.ndarray, lateral: np.ndarray, normal: np.ndarray, width: np.ndarray,
           curl: float, n_t: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of a strip around a centre line.

    centre, lateral, normal: (n_s, 3); width: (n_s,) mm. Returns vertices (n_s * n_t, 3) and
    uv (n_s * n_t, 2) with u = position along the strip in [0, 1], v = across in [-1, 1].
    """
    n_s = len(centre)
    t = np.linspace(-1.0, 1.0, n_t)
    half = (width / 2.0)[:, None, None]
    off = lateral[:, None, :] * (t[None, :, None] * half) + normal[:, None, :] * (
        curl * (t[None, :, None] ** 2) * half
    )
    verts = (centre[:, None, :] + off).reshape(-1, 3)
    s = np.linspace(0.0, 1.0, n_s)
    uu, vv = np.meshgrid(s, t, indexing="ij")
    return verts, np.stack([uu.ravel(), vv.ravel()], 1)


def _petals(p: HeadParams, rng: np.random.Generator, profile: Profile) -> Part:
    n_s, n_t = 11, 5
    pieces = []
    n_rows = 2 if p.n_petals > 30 else 1
    s = np.linspace(0.0, 1.0, n_s)
    for k in range(p.n_petals):
        if rng.uniform() < profile.petal_missing_prob:
            continue
        row = k % n_rows
        phi = 2.0 * np.pi * (k // n_rows + 0.5 * row) / np.ceil(p.n_petals / n_rows) + rng.normal(0.0, 0.05)
        length = p.petal_length_mm * rng.uniform(0.8, 1.15) * (0.9 if row else 1.0)
        width = p.petal_width_mm * rng.uniform(0.8, 1.2)
        droop = np.radians(p.petal_droop_deg * rng.uniform(0.6, 1.3) + (15.0 if row else 0.0))
        elev0 = np.radians(p.petal_elevation_deg + rng.normal(0.0, 8.0) - (8.0 if row else 0.0))
        inset = p.petal_inset_mm * rng.uniform(0.5, 1.3)
        twist = rng.normal(0.0, 0.35)
        curl = p.petal_curl + rng.normal(0.0, 0.12)
        pt, nrm = _ellipse_point_normal(p, np.array([phi]))
        e_r = np.array([nrm[0, 0], nrm[0, 1], 0.0])
        e_t = np.array([-e_r[1], e_r[0], 0.0])
        e_z = np.array([0.0, 0.0, 1.0])
        # centre line by integrating the bending elevation angle
        alpha = elev0 - droop * s**1.6
        ds = length / (n_s - 1)
        radial = np.concatenate([[0.0], np.cumsum(np.cos(alpha[:-1]) * ds)])
        axial = np.concatenate([[0.0], np.cumsum(np.sin(alpha[:-1]) * ds)])
        base = np.array([pt[0, 0], pt[0, 1], 0.0]) - inset * e_r
        rho_base = max(0.0, 1.0 - inset / p.b_mm)
        base[2] = p.dome_mm * (1.0 - rho_base**2) + 1.0 + 1.5 * row
        centre = base + radial[:, None] * e_r + axial[:, None] * e_z
        tangent = np.cos(alpha)[:, None] * e_r + np.sin(alpha)[:, None] * e_z
        normal = np.cross(tangent, e_t)
        tw = twist * s
        lateral = np.cos(tw)[:, None] * e_t + np.sin(tw)[:, None] * normal
        normal = np.cross(tangent, lateral)
        wprof = width * np.clip(np.sin(np.pi * (0.06 + 0.9 * s)) ** 0.45, 0.05, None)
        wprof = wprof * (0.35 + 0.65 * np.clip(s / 0.25, 0.0, 1.0) ** 0.7)
        verts, uv = _sheet(centre, lateral, normal, wprof, curl, n_t)
        col = np.clip(np.asarray(p.petal_color) * np.exp(rng.normal(0.0, 0.07, 3)), 0, 1)
        colors = np.broadcast_to(col.astype(np.float32), verts.shape).copy()
        pieces.append(Part("petals", verts, grid_triangles(n_s, n_t), colors, uv.astype(np.float32), "petal"))
    if not pieces:  # every petal lost: keep a degenerate placeholder far inside the back
        v = np.array([[0.0, 0.0, -p.thickness_mm - 1.0]] * 3)
        return Part("petals", v, np.array([[0, 1, 2]]), np.zeros((3, 3), np.float32),
                    np.zeros((3, 2), np.float32), "petal")
    return Part.concatenate("petals", pieces, "petal")


def _bracts(p: HeadParams, rng: np.random.Generator, profile: Profile) -> Part:
    """Phyllaries: an inner row pressed against the band, an outer row that flares outwards."""
    n_s, n_t = 9, 5
    s = np.linspace(0.0, 1.0, n_s)
    pieces = []
    T = p.thickness_mm
    for k in range(p.n_bracts):
        outer = k % 2 == 1
        phi = 2.0 * np.pi * (k + rng.uniform(-0.3, 0.3)) / p.n_bracts
        if rng.uniform() < profile.bract_full_cover_prob and not outer:
            cover = rng.uniform(1.0, 1.2)
        else:
            cover = rng.uniform(*profile.bract_cover_frac) * (0.7 if outer else 1.0)
        gap = p.bract_gap_mm * rng.uniform(0.8, 1.3) + (2.5 if outer else 0.0)
        t0 = rng.uniform(0.05, 0.35) if not outer else rng.uniform(0.25, 0.6)
        scale0, z0 = back_profile(p, np.array([t0]))
        z_top = -T + cover * T
        flare = rng.uniform(0.0, 0.25) * T + (rng.uniform(0.3, 0.9) * T if outer else 0.0)
        width = rng.uniform(0.18, 0.32) * (p.diameter_mm * np.pi / p.n_bracts) * 2.2
        z = z0[0] + (z_top - z0[0]) * s
        # radial position: from the attachment on the back out to the band (+gap), then flaring
        sc_band = 1.0 - p.band_taper * np.clip(-z / T, 0.0, 1.0)
        reach = np.clip((z - z0[0]) / max(-T - z0[0], 1e-6), 0.0, 1.0) if z0[0] < -T else np.ones_like(z)
        sc = scale0[0] + (sc_band - scale0[0]) * np.sqrt(reach)
        pt, nrm = _ellipse_point_normal(p, np.full(n_s, phi), sc)
        radial_extra = gap * np.sqrt(reach) + flare * s**2.5
        xy = pt + nrm * radial_extra[:, None]
        centre = np.concatenate([xy, z[:, None]], 1)
        e_t = np.stack([-nrm[:, 1], nrm[:, 0], np.zeros(n_s)], 1)
        tangent = np.gradient(centre, axis=0)
        tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
        normal = np.cross(tangent, e_t)
        wprof = width * np.clip(np.sin(np.pi * (0.1 + 0.88 * s)) ** 0.6, 0.04, None)
        verts, uv = _sheet(centre, e_t, normal, wprof, -0.15, n_t)
        col = np.clip(np.asarray(p.bract_color) * np.exp(rng.normal(0.0, 0.12, 3)), 0, 1)
        colors = np.broadcast_to(col.astype(np.float32), verts.shape).copy()
        pieces.append(Part("bracts", verts, grid_triangles(n_s, n_t), colors, uv.astype(np.float32), "bract"))
    return Part.concatenate("bracts", pieces, "bract")


def build_head(p: HeadParams, rng: np.random.Generator, profile: Profile) -> list[Part]:
    """Meshes of one head in the head frame: disc, band, back, bracts, petals.

    Parameters
    ----------
    p : HeadParams
    rng : numpy.random.Generator
        Source of the per-petal and per-bract variation.
    profile : Profile

    Returns
    -------
    list of Part
        In the order disc, band, back, bracts, petals (head frame, mm).
    """
    return [_disc(p), _band(p), _back(p), _bracts(p, rng, profile), _petals(p, rng, profile)]
