"""Ray-cast rendering of a plant: colour shading, exact depth and geometry labels.

One :class:`PlantRenderer` holds one Open3D ``RaycastingScene`` per plant and renders every view
of it. Each pixel casts one ray through its centre (pixel (u, v) at integer coordinates, the
OpenCV convention), with the ray direction's camera-z component 1, so the hit distance is the
z-depth in mm. The geometry id of the hit is the part index (:data:`PART_NAMES`): class 0
(disc_surface) pixels see the ``disc`` geometry, class 1 (disc_edge) pixels see the ``band``;
petals, bracts and everything else occlude them automatically.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import cv2
import numpy as np
import open3d as o3d

from sunkit.errors import ValidationError
from sunkit.synth.camera import CameraPreset, ViewPose
from sunkit.synth.mesh import vertex_normals
from sunkit.synth.scene import PART_NAMES, Plant
from sunkit.synth.textures import FloretField, value_noise

__all__ = ["Lighting", "sample_lighting", "RenderOutput", "PlantRenderer", "DISC_ID", "BAND_ID"]

DISC_ID = PART_NAMES.index("disc")
BAND_ID = PART_NAMES.index("band")


@dataclass(frozen=True)
class Lighting:
    """Sun + sky light of one plant (linear RGB intensities, unit sun direction in world)."""

    sun_dir: tuple[float, float, float]
    sun_rgb: tuple[float, float, float]
    sky_rgb: tuple[float, float, float]
    overcast: bool

    def to_dict(self) -> dict:
        """Plain dict."""
        return asdict(self)


def sample_lighting(rng: np.random.Generator, profile) -> Lighting:
    """Draw the light: sun elevation from ``profile.sun_elevation_deg``, colour temperature jitter,
    overcast skies (weak sun, strong sky) with probability ``profile.overcast_prob``."""
    el = np.radians(rng.uniform(*profile.sun_elevation_deg))
    az = rng.uniform(0.0, 2.0 * np.pi)
    d = (float(np.cos(el) * np.cos(az)), float(np.cos(el) * np.sin(az)), float(np.sin(el)))
    warm = rng.uniform(-0.08, 0.12)
    overcast = bool(rng.uniform() < profile.overcast_prob)
    sun = np.array([1.0 + warm, 1.0, 1.0 - warm]) * (0.35 if overcast else rng.uniform(1.6, 2.4))
    sky = np.array([0.85 - warm, 0.95, 1.1]) * (1.1 if overcast else rng.uniform(0.35, 0.6))
    return Lighting(d, tuple(float(x) for x in sun), tuple(float(x) for x in sky), overcast)


@dataclass(frozen=True)
class RenderOutput:
    """One rendered view.

    Attributes
    ----------
    color : ndarray, shape (H, W, 3), uint8
        sRGB colour image.
    z_mm : ndarray, shape (H, W), float64
        Exact z-depth in mm (``inf`` where nothing was hit).
    geometry_id : ndarray, shape (H, W), int64
        Part index hit by each pixel's ray (-1 = sky).
    cos_incidence : ndarray, shape (H, W), float64
        |cos| between the viewing ray and the hit triangle's normal (0 for sky).
    """

    color: np.ndarray
    z_mm: np.ndarray
    geometry_id: np.ndarray
    cos_incidence: np.ndarray

    def masks(self) -> np.ndarray:
        """Label masks (2, H, W) bool: [disc_surface, disc_edge]."""
        return np.stack([self.geometry_id == DISC_ID, self.geometry_id == BAND_ID])


_LUT_SIZE = 4096
_lin = np.linspace(0.0, 1.0, _LUT_SIZE)
_SRGB_LUT = np.where(_lin <= 0.0031308, 12.92 * _lin, 1.055 * np.power(_lin, 1 / 2.4) - 0.055).astype(np.float32)


def _srgb(x: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> sRGB [0, 1] (look-up table, float32)."""
    i = np.clip(x * (_LUT_SIZE - 1) + 0.5, 0, _LUT_SIZE - 1).astype(np.int32)
    return _SRGB_LUT[i]


@lru_cache(maxsize=16)
def _camera_directions(width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """Ray directions (H*W, 3) float32 in the camera frame with z = 1, pixel centres at integers."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    d = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], -1).reshape(-1, 3).astype(np.float32)
    d.setflags(write=False)
    return d


@lru_cache(maxsize=16)
def _radial2(width: int, height: int) -> np.ndarray:
    """Squared normalised distance from the image centre, (H, W) float32."""
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    r = ((xx - width / 2) ** 2 + (yy - height / 2) ** 2) / ((width / 2) ** 2 + (height / 2) ** 2)
    r.setflags(write=False)
    return r


class PlantRenderer:
    """Ray-casting renderer of one :class:`Plant` (the scene is built once, reused per view).

    Parameters
    ----------
    plant : Plant
    lighting : Lighting
    texture_seed : int
        Seed of the procedural textures (noise lattices).
    """

    def __init__(self, plant: Plant, lighting: Lighting, *, texture_seed: int):
        self.plant = plant
        self.light = lighting
        self.texture_seed = int(texture_seed) % (2**31)
        self.scene = o3d.t.geometry.RaycastingScene()
        verts, tris, cols, uvs, norms, tri_off, mats = [], [], [], [], [], [], []
        v_off = t_off = 0
        for part in plant.parts:
            gid = self.scene.add_triangles(
                o3d.core.Tensor(part.vertices.astype(np.float32)),
                o3d.core.Tensor(part.triangles.astype(np.uint32)),
            )
            if gid != len(tri_off):
                raise RuntimeError(f"RaycastingScene gave geometry id {gid}, expected {len(tri_off)}")
            verts.append(part.vertices)
            tris.append(part.triangles + v_off)
            cols.append(part.colors)
            uvs.append(part.uv)
            norms.append(vertex_normals(part.vertices, part.triangles))
            tri_off.append(t_off)
            mats.append(part.material)
            v_off += len(part.vertices)
            t_off += len(part.triangles)
        self.V = np.concatenate(verts)
        self.T = np.concatenate(tris)
        self.C = np.concatenate(cols).astype(np.float32)
        self.UV = np.concatenate(uvs).astype(np.float32)
        self.N = np.concatenate(norms).astype(np.float32)
        self.attr = np.concatenate([self.C, self.UV, self.N], 1)  # [n_vertices, 8]
        thin = {"petals", "leaves", "bracts", "distractors"}
        n_base = len(PART_NAMES)  # parts after these (field scenes) are thin by their material
        self.thin = np.array([p.name in thin if i < n_base else p.material in ("petal", "bract", "leaf")
                              for i, p in enumerate(plant.parts)])
        self.tri_offset = np.asarray(tri_off, np.int64)
        self.materials = mats
        self.n_triangles = t_off
        self.florets = FloretField(plant.head)
        # a neighbouring head's disc (field scenes) has its own florets and colours
        self.part_florets = {nb.first_part: FloretField(nb.head) for nb in plant.neighbours}

    def cast(self, pose: ViewPose, preset: CameraPreset, window: tuple[int, int, int, int] | None = None) -> dict:
        """Cast one ray per pixel (of ``window`` ``(x0, y0, w, h)`` px when given, else of the whole
        image); returns numpy arrays t_hit (H*W,), geometry_ids, primitive_ids, primitive_uvs
        (H*W, 2), primitive_normals (H*W, 3) and the ray directions (H*W, 3) float32."""
        if window is None:
            d_cam = _camera_directions(preset.width, preset.height, preset.fx, preset.fy, preset.cx, preset.cy)
        else:
            x0, y0, w, h = window
            d_cam = _camera_directions(w, h, preset.fx, preset.fy, preset.cx - x0, preset.cy - y0)
        rays = np.empty((len(d_cam), 6), np.float32)
        rays[:, :3] = pose.C
        # (R @ d^T)^T: the same BLAS product as d @ R^T, bit for bit, but ~8x faster for a 3-wide matrix
        rays[:, 3:] = (pose.R_wc.astype(np.float32) @ d_cam.T).T
        out = self.scene.cast_rays(o3d.core.Tensor.from_numpy(rays))
        res = {k: out[k].numpy() for k in ("t_hit", "geometry_ids", "primitive_ids", "primitive_uvs", "primitive_normals")}
        res["dirs"] = rays[:, 3:]
        return res

    def render(self, pose: ViewPose, preset: CameraPreset, rng: np.random.Generator, *,
               exposure: float = 1.0, window: tuple[int, int, int, int] | None = None) -> RenderOutput:
        """Render colour, exact depth and geometry ids of one view.

        Parameters
        ----------
        pose : ViewPose
        preset : CameraPreset
        rng : numpy.random.Generator
            Colour-sensor noise.
        exposure : float
            Multiplies the linear radiance before the sRGB curve.
        window : (x0, y0, w, h) int, optional
            Render only these pixels of the image (inside it): the arrays are (h, w), shaded as the
            same pixels of the whole image would be (vignetting and blur of the whole image; the blur
            reflects at the window's border instead of reading its neighbours).
        """
        W_full, H_full = preset.width, preset.height
        if window is None:
            W, H, x0, y0 = W_full, H_full, 0, 0
        else:
            x0, y0, W, H = (int(v) for v in window)
            if W < 1 or H < 1 or x0 < 0 or y0 < 0 or x0 + W > W_full or y0 + H > H_full:
                raise ValidationError(f"window: expected (x0, y0, w, h) inside the {W_full}x{H_full} image, got {window}")
        r = self.cast(pose, preset, window)
        gid_raw = r["geometry_ids"]
        hit = gid_raw != o3d.t.geometry.RaycastingScene.INVALID_ID
        idx = np.flatnonzero(hit)
        g = gid_raw[idx].astype(np.int64)
        dirs = r["dirs"]
        d = dirs[idx]
        d = d / np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]
        tri = self.tri_offset[g] + r["primitive_ids"][idx].astype(np.int64)
        vid = self.T[tri]  # [n, 3]
        bary = r["primitive_uvs"][idx]
        w0, w1, w2 = (1.0 - bary[:, 0] - bary[:, 1])[:, None], bary[:, 0:1], bary[:, 1:2]

        attr = self.attr[vid[:, 0]] * w0 + self.attr[vid[:, 1]] * w1 + self.attr[vid[:, 2]] * w2
        albedo, uv, n_s = attr[:, 0:3], attr[:, 3:5], attr[:, 5:8]
        n_s /= np.maximum(np.sqrt(np.einsum("ij,ij->i", n_s, n_s)), 1e-12)[:, None]
        n_f = r["primitive_normals"][idx]
        dot_f = np.einsum("ij,ij->i", n_f, d)
        cos_f = np.abs(dot_f)
        # two-sided: both normals face the camera
        n_s = n_s * np.where(np.einsum("ij,ij->i", n_s, d) > 0, -1.0, 1.0).astype(np.float32)[:, None]
        n_f = n_f * np.where(dot_f > 0, -1.0, 1.0).astype(np.float32)[:, None]
        t_hit = r["t_hit"][idx]
        P = pose.C.astype(np.float32) + t_hit[:, None] * dirs[idx]
        albedo = self._texture(g, uv, P, albedo)
        # light: sun with ray-cast shadows, hemispherical sky, translucency of thin parts, highlight
        L = np.asarray(self.light.sun_dir, np.float32)
        ndl = n_s @ L
        lit = ndl > 0
        occluded = np.zeros(len(idx), bool)
        if np.any(lit):
            sr = np.empty((int(lit.sum()), 6), np.float32)
            sr[:, :3] = P[lit] + n_f[lit] * 0.4
            sr[:, 3:] = L
            occluded[lit] = self.scene.test_occlusions(o3d.core.Tensor.from_numpy(sr), tnear=0.05, tfar=1e6).numpy()
        sun = np.asarray(self.light.sun_rgb, np.float32)
        sky = np.asarray(self.light.sky_rgb, np.float32)
        sunlit = lit & ~occluded
        direct = np.where(sunlit, ndl, 0.0)
        trans = np.where(self.thin[g] & (ndl < 0), -0.35 * ndl, 0.0)
        hemi = 0.55 + 0.45 * n_s[:, 2]
        radiance = albedo * (sky[None] * hemi[:, None] + sun[None] * (direct + trans)[:, None])
        hv = L[None] - d
        hv /= np.maximum(np.sqrt(np.einsum("ij,ij->i", hv, hv)), 1e-12)[:, None]
        spec = np.where(sunlit, np.clip(np.einsum("ij,ij->i", n_s, hv), 0, 1) ** 40, 0.0) * 0.06
        radiance += spec[:, None] * sun[None]
        img = np.empty((H * W, 3), np.float32)
        miss = np.flatnonzero(~hit)
        if len(miss):
            dm = dirs[miss]
            img[miss] = self._sky(dm[:, 2] / np.sqrt(np.einsum("ij,ij->i", dm, dm)))
        img[idx] = radiance
        img = img.reshape(H, W, 3)
        # colour sensor: exposure, vignetting, white balance, blur, sRGB, noise
        gain = exposure * np.exp(rng.normal(0.0, 0.04, 3)).astype(np.float32)
        img *= (1.0 - np.float32(rng.uniform(0.1, 0.35)) * _radial2(W_full, H_full)[y0:y0 + H, x0:x0 + W])[..., None]
        img *= gain[None, None]
        blur_px = rng.uniform(0.45, 0.8) if rng.uniform() > 0.15 else rng.uniform(0.9, 1.8)  # sometimes defocused
        img = cv2.GaussianBlur(img, (0, 0), blur_px * W_full / 640.0)
        img = _srgb(img) * 255.0 + (rng.standard_normal(img.shape, np.float32) * np.float32(rng.uniform(1.5, 4.5)))
        color = np.clip(img + 0.5, 0, 255).astype(np.uint8)
        z = np.full(H * W, np.inf)
        z[idx] = t_hit
        gid = np.full(H * W, -1, np.int64)
        gid[idx] = g
        cos_inc = np.zeros(H * W, np.float32)
        cos_inc[idx] = cos_f
        return RenderOutput(color, z.reshape(H, W), gid.reshape(H, W), cos_inc.reshape(H, W))

    def _sky(self, dz: np.ndarray) -> np.ndarray:
        """Sky radiance (N, 3) float32 for unit ray directions with world-z component ``dz``."""
        el = np.clip(dz, -1, 1)[:, None].astype(np.float32)
        if self.light.overcast:
            return (np.array([0.55, 0.57, 0.60], np.float32) * (0.85 + 0.3 * el)).astype(np.float32)
        horizon = np.array([0.62, 0.70, 0.80], np.float32)
        zenith = np.array([0.18, 0.35, 0.75], np.float32)
        k = np.clip(el, 0, 1) ** 0.6
        return horizon * (1 - k) + zenith * k

    def _texture(self, g: np.ndarray, uv: np.ndarray, P: np.ndarray, albedo: np.ndarray) -> np.ndarray:
        """Albedo (N, 3) after the per-material procedural texture."""
        out = albedo.copy()
        seed = self.texture_seed
        # the hits of each part as index ranges of one stable sort: no full-length mask per part
        order = np.argsort(g, kind="stable")
        cuts = np.searchsorted(g[order], np.arange(len(self.materials) + 1))
        for part_id, mat in enumerate(self.materials):
            m = order[cuts[part_id] : cuts[part_id + 1]]
            if len(m) == 0:
                continue
            a, q, p = albedo[m], uv[m], P[m]
            if mat == "disc":
                out[m] = self.part_florets.get(part_id, self.florets).albedo(q)
            elif mat == "petal":
                veins = 1.0 - 0.18 * np.abs(np.cos(np.pi * q[:, 1] * 4.5)) ** 6
                base = 0.72 + 0.28 * np.clip(q[:, 0] / 0.25, 0, 1)
                n = value_noise(p, 6.0, seed + 1, 1)
                out[m] = a * (veins * base * (0.9 + 0.2 * n))[:, None]
            elif mat == "bract":
                n = value_noise(p, 3.0, seed + 2, 2)
                mid = 1.0 + 0.25 * np.exp(-((q[:, 1] / 0.15) ** 2))
                tip = 1.0 - 0.35 * np.clip((q[:, 0] - 0.7) / 0.3, 0, 1)
                out[m] = a * (mid * tip * (0.75 + 0.5 * n))[:, None]
            elif mat == "band":
                n = value_noise(p, 4.0, seed + 3, 2)
                stripes = 1.0 + 0.06 * np.sin(q[:, 0] * 2 * np.pi * 180.0)
                out[m] = a * (stripes * (0.8 + 0.4 * n))[:, None]
            elif mat == "stem":
                n = value_noise(p * np.array([1.0, 1.0, 0.2]), 5.0, seed + 4, 2)
                out[m] = a * (0.75 + 0.5 * n)[:, None]
            elif mat == "leaf":
                mid = 1.0 + 0.6 * np.exp(-((q[:, 1] / 0.04) ** 2))
                lat = 1.0 + 0.18 * np.exp(-(((np.mod(q[:, 0] * 7.0 - np.abs(q[:, 1]) * 2.5, 1.0) - 0.5) / 0.06) ** 2))
                n = value_noise(p, 20.0, seed + 5, 2)
                out[m] = a * (mid * lat * (0.8 + 0.4 * n))[:, None]
            elif mat == "ground":
                n1 = value_noise(p[:, :2], 300.0, seed + 6, 2)
                n2 = value_noise(p[:, :2], 15.0, seed + 7, 2)
                grass = np.clip((n1 - 0.5) * 5.0, 0, 1)[:, None]
                soil = a * (0.6 + 0.8 * n2)[:, None]
                out[m] = soil * (1 - grass) + np.array([0.06, 0.14, 0.03]) * (0.6 + 0.8 * n2)[:, None] * grass
            elif mat == "foliage":
                n1 = value_noise(p, 120.0, seed + 8, 2)
                n2 = value_noise(p, 25.0, seed + 9, 1)
                flower = (n1 > 0.84)[:, None]
                fol = a * (0.4 + 1.2 * n1 * n2)[:, None]
                out[m] = np.where(flower, np.array([0.5, 0.3, 0.02]) * n2[:, None], fol)
        return out
