"""Denoising: the paper's voxel "accelerated filtering", statistical and radius outlier removal,
main-cluster selection (unorganised points, KD-tree), and the organised-image equivalent used by
the measurement chain (pixel neighbourhoods of the depth image instead of a KD-tree).

Every function is deterministic and returns the indices it kept, so a caller can carry colours,
pixel positions or labels along.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from sunkit.cloud.project import valid_depth
from sunkit.errors import ValidationError

__all__ = [
    "DenoiseResult",
    "voxel_downsample",
    "remove_statistical_outliers",
    "remove_radius_outliers",
    "largest_cluster",
    "denoise",
    "depth_inliers",
]


@dataclass(frozen=True)
class DenoiseResult:
    """Points kept by a denoising step.

    Attributes
    ----------
    points : (M, 3) float64
        Kept points, mm (a subset of the input rows, in input order).
    indices : (M,) int64
        Their row indices in the input.
    """

    points: np.ndarray
    indices: np.ndarray

    def __len__(self) -> int:
        return len(self.indices)


def _as_points(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValidationError(f"points must be (N, 3), got shape {p.shape}")
    return p


def voxel_downsample(points: np.ndarray, *, voxel_mm: float) -> np.ndarray:
    """One representative point per occupied voxel (the point nearest the voxel's centroid).

    Parameters
    ----------
    points : (N, 3) float
        Millimetres.
    voxel_mm : float, keyword-only
        Voxel edge length (> 0).

    Returns
    -------
    (M,) int64
        Sorted indices of the representatives.
    """
    p = _as_points(points)
    if voxel_mm <= 0:
        raise ValidationError(f"voxel_mm must be > 0, got {voxel_mm}")
    if len(p) == 0:
        return np.zeros(0, dtype=np.int64)
    key = np.floor((p - p.min(0)) / voxel_mm).astype(np.int64)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, inv, p)
    cen = sums / counts[:, None]
    d = np.linalg.norm(p - cen[inv], axis=1)
    order = np.lexsort((d, inv))  # by voxel, then distance
    first = np.ones(len(order), dtype=bool)
    first[1:] = inv[order[1:]] != inv[order[:-1]]
    return np.sort(order[first]).astype(np.int64)


def remove_statistical_outliers(points: np.ndarray, *, k: int = 20, std_ratio: float = 2.0) -> np.ndarray:
    """Statistical outlier removal (as in PCL/Open3D): keep points whose mean distance to their k
    nearest neighbours is at most ``mean + std_ratio * std`` of that statistic.

    Returns
    -------
    (M,) int64
        Kept indices.
    """
    p = _as_points(points)
    if len(p) <= k:
        return np.arange(len(p), dtype=np.int64)
    d, _ = cKDTree(p).query(p, k=k + 1)
    md = d[:, 1:].mean(1)
    return np.nonzero(md <= md.mean() + std_ratio * md.std())[0].astype(np.int64)


def remove_radius_outliers(points: np.ndarray, *, radius_mm: float, min_neighbors: int = 5) -> np.ndarray:
    """Keep points with at least ``min_neighbors`` others within ``radius_mm``; returns kept indices."""
    p = _as_points(points)
    if len(p) == 0:
        return np.zeros(0, dtype=np.int64)
    n = cKDTree(p).query_ball_point(p, r=radius_mm, return_length=True) - 1
    return np.nonzero(n >= min_neighbors)[0].astype(np.int64)


def largest_cluster(points: np.ndarray, *, radius_mm: float) -> np.ndarray:
    """Indices of the largest connected cluster (points linked when closer than ``radius_mm``)."""
    p = _as_points(points)
    if len(p) == 0:
        return np.zeros(0, dtype=np.int64)
    pairs = cKDTree(p).query_pairs(r=radius_mm, output_type="ndarray")
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(p), len(p)))
    _, lab = connected_components(g, directed=False)
    big = np.argmax(np.bincount(lab))
    return np.nonzero(lab == big)[0].astype(np.int64)


def denoise(
    points: np.ndarray,
    *,
    voxel_mm: float | None = None,
    sor_k: int | None = 20,
    sor_std: float = 2.0,
    radius_mm: float | None = None,
    min_neighbors: int = 5,
    cluster_mm: float | None = None,
) -> DenoiseResult:
    """The unorganised denoising chain: voxel downsampling, statistical and radius outlier removal,
    largest cluster (each step optional, applied in that order).

    Parameters
    ----------
    points : (N, 3) float
        Millimetres.
    voxel_mm : float or None, keyword-only
        Voxel size of the downsampling ("accelerated filtering"); None = skip.
    sor_k, sor_std : keyword-only
        Statistical outlier removal neighbours and threshold; ``sor_k=None`` = skip.
    radius_mm, min_neighbors : keyword-only
        Radius outlier removal; ``radius_mm=None`` = skip.
    cluster_mm : float or None, keyword-only
        Link distance of the main-cluster step; None = skip.

    Returns
    -------
    DenoiseResult
        Kept points and their indices into ``points``.
    """
    p = _as_points(points)
    idx = np.arange(len(p), dtype=np.int64)
    if voxel_mm is not None:
        idx = idx[voxel_downsample(p[idx], voxel_mm=voxel_mm)]
    if sor_k is not None:
        idx = idx[remove_statistical_outliers(p[idx], k=sor_k, std_ratio=sor_std)]
    if radius_mm is not None:
        idx = idx[remove_radius_outliers(p[idx], radius_mm=radius_mm, min_neighbors=min_neighbors)]
    if cluster_mm is not None:
        idx = idx[largest_cluster(p[idx], radius_mm=cluster_mm)]
    return DenoiseResult(points=p[idx], indices=idx)


def depth_inliers(
    depth_mm: np.ndarray,
    mask: np.ndarray,
    *,
    erode_px: int = 2,
    window_px: int = 5,
    k_mad: float = 4.0,
    min_jump_mm: float = 1.0,
) -> np.ndarray:
    """Organised denoising: keep mask pixels whose depth agrees with their pixel neighbourhood.

    A depth image is an organised point cloud, so the neighbours of a pixel are its adjacent pixels:
    no KD-tree is needed. The test compares each depth with the median of its ``window_px`` square
    (pixels whose window is not fully valid inside the mask are dropped, which also removes the
    flying pixels along the mask border and around holes), with a threshold of ``k_mad`` robust
    standard deviations of that difference over the region (at least ``min_jump_mm``).

    Parameters
    ----------
    depth_mm : (H, W) float
        Millimetres; 0 or NaN = no measurement.
    mask : (H, W) bool
        Region.
    erode_px : int, keyword-only
        Pixels dropped along the region's border before the test (3x3 cross steps).
    window_px : int, keyword-only
        Median window, 3 or 5.
    k_mad : float, keyword-only
    min_jump_mm : float, keyword-only

    Returns
    -------
    (H, W) bool
        Inlier pixels (a subset of ``mask``).
    """
    d = np.asarray(depth_mm, dtype=np.float64)
    m = np.asarray(mask, dtype=bool)
    if d.shape != m.shape or d.ndim != 2:
        raise ValidationError(f"depth_inliers: depth {d.shape} and mask {m.shape} must be the same (H, W)")
    if window_px not in (3, 5):
        raise ValidationError(f"depth_inliers: window_px must be 3 or 5, got {window_px}")
    out = np.zeros(m.shape, dtype=bool)
    rows, cols = np.nonzero(m)
    if len(rows) == 0:
        return out
    pad = window_px // 2 + erode_px + 1
    r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, m.shape[0])
    c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, m.shape[1])
    dc, mc = d[r0:r1, c0:c1], m[r0:r1, c0:c1]
    ok = valid_depth(dc) & mc
    if erode_px > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
        core = cv2.erode(mc.astype(np.uint8), kernel, iterations=int(erode_px)).astype(bool)
    else:
        core = mc
    # pixels whose whole window is valid and inside the mask
    full = cv2.erode(ok.astype(np.uint8), np.ones((window_px, window_px), np.uint8)).astype(bool) & core
    if not full.any():
        return out
    # median on a float32 copy (cv2's median supports float32 for 3 and 5)
    med = cv2.medianBlur(np.where(ok, dc, 0).astype(np.float32), window_px)
    diff = dc[full] - med[full]
    s = 1.4826 * np.median(np.abs(diff - np.median(diff)))
    thr = max(k_mad * s, min_jump_mm)
    sub = np.zeros_like(full)
    sub[full] = np.abs(diff) <= thr
    out[r0:r1, c0:c1] = sub
    return out
