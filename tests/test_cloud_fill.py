"""sunkit.cloud.fill: points completed from a surface inside a mask."""

from __future__ import annotations

import numpy as np
from test_measure_helpers import intrinsics

from sunkit.cloud import back_project, fill, fit_plane


def test_fill_completes_holes_only_inside_mask():
    intr = intrinsics(80, 60, 100.0)
    depth = np.full((60, 80), 500.0)
    mask = np.zeros((60, 80), bool)
    mask[10:50, 10:70] = True
    depth[20:30, 20:30] = 0  # a hole
    surf = fit_plane(back_project(depth, mask, intr))
    pts, measured = fill(mask, intr, surf, depth_mm=depth)
    assert len(pts) == mask.sum()
    assert (~measured).sum() == 100
    np.testing.assert_allclose(pts[:, 2], 500.0, atol=1e-6)
    up, _ = fill(mask, intr, surf, upsample=2)
    assert len(up) == 4 * mask.sum()
