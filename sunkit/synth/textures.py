"""Procedural textures (albedo modulation) evaluated at ray hits, vectorised over pixels."""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np
from scipy.spatial import cKDTree

from sunkit.synth.head import GOLDEN_ANGLE, HeadParams

__all__ = ["value_noise", "FloretField"]


_TEX = 256


@lru_cache(maxsize=64)
def _noise_texture(seed: int) -> np.ndarray:
    """A tileable (256, 256) float32 texture of smooth noise in [0, 1] (one texel = one feature)."""
    rng = np.random.default_rng(int(seed) & 0x7FFFFFFF)
    t = rng.standard_normal((_TEX, _TEX)).astype(np.float32)
    t = cv2.GaussianBlur(np.tile(t, (3, 3)), (0, 0), 1.0)[_TEX : 2 * _TEX, _TEX : 2 * _TEX]
    t = (t - t.min()) / max(float(t.max() - t.min()), 1e-9)
    t.setflags(write=False)
    return t


def _lookup(tex: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear, wrapping lookup of ``tex`` at texel coordinates (N,) -> (N,) float32."""
    n = len(u)
    if n == 0:
        return np.zeros(0, np.float32)
    cols = 1024
    rows = -(-n // cols)
    mu = np.zeros(rows * cols, np.float32)
    mv = np.zeros(rows * cols, np.float32)
    mu[:n] = u
    mv[:n] = v
    mu -= np.floor(mu * np.float32(1.0 / _TEX)) * np.float32(_TEX)
    mv -= np.floor(mv * np.float32(1.0 / _TEX)) * np.float32(_TEX)
    out = cv2.remap(tex, mu.reshape(rows, cols), mv.reshape(rows, cols), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_WRAP)
    return out.reshape(-1)[:n]


def value_noise(points_mm: np.ndarray, scale_mm: float, seed: int, octaves: int = 2) -> np.ndarray:
    """Smooth noise in [0, 1] at 2-D or 3-D points (texture look-ups, deterministic per ``seed``).

    Parameters
    ----------
    points_mm : ndarray, shape (N, 2) or (N, 3)
    scale_mm : float
        Feature size of the first octave.
    seed : int
    octaves : int
        Each further octave halves the feature size and the amplitude.

    Returns
    -------
    ndarray, shape (N,), float32
    """
    pts = np.asarray(points_mm, np.float32)
    tex = _noise_texture(int(seed) % 4)  # four shared textures, decorrelated by a per-seed shift
    shift = float(((int(seed) * 2654435761) >> 7) % (_TEX * 64)) / 64.0
    total = np.zeros(len(pts), np.float32)
    amp, norm, scale = 1.0, 0.0, float(scale_mm)
    for o in range(octaves):
        k = np.float32(1.0 / scale)
        off = 37.0 * o + shift
        if pts.shape[1] == 2:
            n = _lookup(tex, pts[:, 0] * k + off, pts[:, 1] * k + off)
        else:
            # two skewed projections of the 3-D point, averaged and re-stretched
            a = _lookup(tex, (pts[:, 0] + 0.6 * pts[:, 2]) * k + off, (pts[:, 1] - 0.4 * pts[:, 2]) * k)
            b = _lookup(tex, (pts[:, 1] + 0.5 * pts[:, 0]) * k + 101.0 + off, (pts[:, 2] - 0.3 * pts[:, 0]) * k)
            n = np.clip(0.5 + (a + b - 1.0) * 1.4, 0.0, 1.0)
        total += np.float32(amp) * n
        norm += amp
        amp *= 0.5
        scale *= 0.5
    return total / np.float32(norm)


class FloretField:
    """Disc florets on a Vogel (phyllotaxis) spiral: floret n at normalised radius sqrt(n / N).

    Parameters
    ----------
    head : HeadParams
    """

    def __init__(self, head: HeadParams):
        a, b = head.a_mm, head.b_mm
        n = max(50, int(np.pi * a * b / head.floret_spacing_mm**2 * 1.1))
        k = np.arange(n)
        rho = np.sqrt((k + 0.5) / n)
        ang = k * GOLDEN_ANGLE
        self.xy = np.stack([a * rho * np.cos(ang), b * rho * np.sin(ang)], 1)
        self.rho = rho
        self.tree = cKDTree(self.xy)
        self.spacing = head.floret_spacing_mm
        self.head = head
        rs = np.random.default_rng(n)  # fixed per head size: part of the deterministic texture
        self.jitter = rs.uniform(0.75, 1.25, n)
        self.pollen = rs.uniform(size=n)

    def albedo(self, xy_mm: np.ndarray) -> np.ndarray:
        """Linear RGB albedo (N, 3) of the disc at head-frame points ``xy_mm`` (N, 2)."""
        h = self.head
        dist, idx = self.tree.query(xy_mm, k=1)
        rho = self.rho[idx]
        centre = np.asarray(h.centre_color)
        disc = np.asarray(h.disc_color)
        # young (green) florets in the centre, mature brown outside, a ring of open florets with pollen
        t = np.clip((rho - 0.12) / 0.25, 0.0, 1.0)[:, None]
        base = centre * (1 - t) + disc * t
        ring = np.exp(-(((rho - h.pollen_radius) / 0.08) ** 2))
        pollen = (self.pollen[idx] < 0.55 * ring)[:, None]
        base = np.where(pollen, np.array([0.55, 0.38, 0.04]), base)
        dimple = 1.0 - 0.55 * np.clip(dist / (0.6 * self.spacing), 0.0, 1.0) ** 2
        return base * (dimple * self.jitter[idx])[:, None]
