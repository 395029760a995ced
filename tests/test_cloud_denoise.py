"""sunkit.cloud.denoise: voxel downsampling, outlier removal and the organised depth-inlier test."""

from __future__ import annotations

import numpy as np

from sunkit.cloud import denoise, depth_inliers, voxel_downsample


def test_voxel_downsample_keeps_one_point_per_voxel():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 10, (2000, 3))
    idx = voxel_downsample(p, voxel_mm=5.0)
    assert len(idx) == 8
    assert np.all(np.diff(idx) > 0)


def test_denoise_removes_far_outliers_and_returns_indices():
    rng = np.random.default_rng(1)
    p = np.column_stack([rng.uniform(0, 100, 3000), rng.uniform(0, 100, 3000), rng.normal(500, 0.5, 3000)])
    p[:20, 2] += 300.0
    res = denoise(p, sor_k=10, sor_std=2.0, radius_mm=10.0, min_neighbors=3, cluster_mm=15.0)
    assert not np.any(res.indices < 20)
    np.testing.assert_array_equal(res.points, p[res.indices])
    assert len(res) > 2800


def test_depth_inliers_rejects_spikes_and_border():
    rng = np.random.default_rng(2)
    depth = 500.0 + rng.normal(0, 0.5, (60, 80))
    mask = np.zeros((60, 80), bool)
    mask[10:50, 10:70] = True
    depth[30, 40] = 560.0
    inl = depth_inliers(depth, mask, erode_px=2)
    assert not inl[30, 40]
    assert not inl[10, 10] and inl[20, 20]
    assert not np.any(inl & ~mask)


def test_depth_inliers_all_zero_depth_gives_nothing():
    mask = np.ones((20, 20), bool)
    assert not depth_inliers(np.zeros((20, 20)), mask).any()
