"""Depth-sensor model of an active-stereo RGB-D camera (RealSense D4xx-like).

Applied to the exact z-depth of a ray-cast frame:

1. axial noise with RMS ``sigma(z) = noise_scale * z**2 * subpixel_px / (depth_fx_px * baseline_mm)``
   (about 1 mm at 0.5 m and 4 mm at 1 m for a D435), part spatially correlated, part white;
2. speckle: a small fraction of pixels with several times that noise;
3. flying pixels: at depth discontinuities some pixels take a depth between the two sides;
4. missing depth at grazing incidence (ramping from ``grazing_start_deg`` to ``grazing_full_deg``)
   and in random elliptical blobs, and outside ``[min_range_mm, max_range_mm]``;
5. quantisation to uint16 with ``depth_scale`` metres per unit (0 = no measurement).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

__all__ = ["DepthSensor", "axial_noise_rms_mm", "apply_depth_sensor"]


@dataclass(frozen=True)
class DepthSensor:
    """Parameters of the depth-noise model (lengths mm, angles degrees)."""

    depth_fx_px: float = 390.0
    baseline_mm: float = 50.0
    subpixel_px: float = 0.08
    noise_scale: float = 1.0
    correlated_fraction: float = 0.6  # share of the noise variance that is spatially smooth
    correlation_px: float = 3.0  # Gaussian sigma of the smooth noise component
    speckle_fraction: float = 0.004
    speckle_gain: float = 6.0
    flying_prob: float = 0.5  # chance an edge pixel flies
    edge_jump_mm: float = 25.0  # depth step that counts as a discontinuity
    grazing_start_deg: float = 72.0
    grazing_full_deg: float = 86.0
    blob_rate: float = 1.5  # expected random holes per 0.3 megapixel frame
    blob_radius_px: tuple[float, float] = (2.0, 12.0)
    min_range_mm: float = 280.0
    max_range_mm: float = 10000.0
    depth_scale: float = 0.001  # metres per depth unit

    def to_dict(self) -> dict:
        """Plain dict of the parameters."""
        d = asdict(self)
        d["blob_radius_px"] = list(self.blob_radius_px)
        return d


def axial_noise_rms_mm(z_mm: np.ndarray | float, sensor: DepthSensor) -> np.ndarray | float:
    """Axial depth-noise RMS (mm) at depth ``z_mm``: ``z**2 * subpixel / (f * B)`` times ``noise_scale``."""
    return sensor.noise_scale * np.square(z_mm) * sensor.subpixel_px / (sensor.depth_fx_px * sensor.baseline_mm)


def apply_depth_sensor(z_mm: np.ndarray, cos_incidence: np.ndarray, rng: np.random.Generator,
                       sensor: DepthSensor) -> np.ndarray:
    """Turn an exact z-depth image into a sensor depth image.

    Parameters
    ----------
    z_mm : ndarray, shape (H, W), float
        Exact z-depth in mm; ``inf`` or 0 where the ray hit nothing.
    cos_incidence : ndarray, shape (H, W), float
        |cos| of the angle between the viewing ray and the surface normal (1 = head-on).
    rng : numpy.random.Generator
    sensor : DepthSensor

    Returns
    -------
    ndarray, shape (H, W), uint16
        Depth in units of ``sensor.depth_scale`` metres; 0 = no measurement.
    """
    H, W = z_mm.shape
    f32 = np.float32
    valid = np.isfinite(z_mm) & (z_mm > 0)
    z = np.where(valid, z_mm, 0.0).astype(f32)
    sigma = (sensor.noise_scale * sensor.subpixel_px / (sensor.depth_fx_px * sensor.baseline_mm)) * z * z
    white = rng.standard_normal((H, W), dtype=f32)
    smooth = cv2.GaussianBlur(rng.standard_normal((H, W), dtype=f32), (0, 0), sensor.correlation_px)
    smooth *= f32(1.0 / max(float(smooth.std()), 1e-9))
    cf = sensor.correlated_fraction
    noise = f32(np.sqrt(cf)) * smooth + f32(np.sqrt(1.0 - cf)) * white
    speckle = rng.random((H, W), dtype=f32) < sensor.speckle_fraction
    noise[speckle] *= f32(sensor.speckle_gain)
    out = z + sigma * noise
    # flying pixels: a pixel next to a depth step takes a depth between both sides
    big = np.where(valid, z, f32(1e7))
    kernel = np.ones((3, 3), np.uint8)
    zmax = cv2.dilate(big, kernel)
    zmin = cv2.erode(big, kernel)
    edge = valid & ((zmax - zmin) > sensor.edge_jump_mm) & (zmax < 1e7)
    fly = edge & (rng.random((H, W), dtype=f32) < sensor.flying_prob)
    if fly.any():
        mix = rng.random(int(fly.sum()), dtype=f32)
        out[fly] = zmin[fly] + mix * (zmax[fly] - zmin[fly])
    # dropouts: grazing incidence, random blobs, range limits
    c0 = np.cos(np.radians(sensor.grazing_start_deg))
    cos = np.clip(np.asarray(cos_incidence, f32), 0.0, 1.0)
    grazing = cos < c0
    drop = np.zeros((H, W), bool)
    if grazing.any():
        ang = np.degrees(np.arccos(cos[grazing]))
        p_drop = np.clip((ang - sensor.grazing_start_deg) / (sensor.grazing_full_deg - sensor.grazing_start_deg), 0, 1)
        drop[grazing] = rng.random(len(ang), dtype=f32) < p_drop
    n_blobs = int(rng.poisson(sensor.blob_rate * H * W / 3.0e5))
    if n_blobs:
        holes = np.zeros((H, W), np.uint8)
        for _ in range(n_blobs):
            cx, cy = int(rng.integers(0, W)), int(rng.integers(0, H))
            ax = rng.uniform(*sensor.blob_radius_px) * W / 640.0
            ay = ax * rng.uniform(0.4, 1.0)
            cv2.ellipse(holes, (cx, cy), (max(1, int(ax)), max(1, int(ay))), float(rng.uniform(0, 180)), 0, 360, 1, -1)
        drop |= holes.astype(bool)
    ok = valid & ~drop & (out >= sensor.min_range_mm) & (out <= sensor.max_range_mm)
    units = np.rint(out * f32(1.0 / (sensor.depth_scale * 1000.0)))
    return np.where(ok, np.clip(units, 1, 65535), 0).astype(np.uint16)
