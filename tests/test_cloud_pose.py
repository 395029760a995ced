"""sunkit.cloud.pose: the PCA pose of a point cloud."""

from __future__ import annotations

import numpy as np
import pytest

from sunkit.cloud import standardize_pose
from sunkit.errors import MeasurementError


def test_standardize_pose_sign_rule_and_axes():
    rng = np.random.default_rng(6)
    local = rng.normal(0, 1, (5000, 3)) * (30.0, 10.0, 1.0)
    ang = np.radians(35)
    R = np.array([[np.cos(ang), -np.sin(ang), 0], [np.sin(ang), np.cos(ang), 0], [0, 0, 1]])
    p = local @ R.T + (10, -20, 800)
    pose = standardize_pose(p)
    assert np.linalg.det(pose.rotation) == pytest.approx(1.0)
    assert pose.normal @ -pose.center > 0  # e3 towards the camera
    assert abs(pose.rotation[0] @ R[:, 0]) > 0.999
    assert pose.rotation[0, 0] >= 0
    assert pose.variances[0] > pose.variances[1] > pose.variances[2]
    np.testing.assert_allclose(pose.to_camera(pose.points), p, atol=1e-9)


def test_standardize_pose_rejects_nan():
    p = np.ones((10, 3))
    p[0, 0] = np.nan
    with pytest.raises(MeasurementError, match="NaN"):
        standardize_pose(p)
