"""Pose standardisation by principal component analysis."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sunkit.cloud.fastnp import cross3
from sunkit.errors import MeasurementError

__all__ = ["Pose", "standardize_pose"]


@dataclass(frozen=True)
class Pose:
    """A PCA pose of a point cloud.

    Attributes
    ----------
    center : (3,) float64
        Centroid, mm, camera frame.
    rotation : (3, 3) float64
        Rows are the principal axes e1, e2, e3 in the camera frame (largest to smallest variance);
        ``local = (points - center) @ rotation.T``. A proper rotation (det = +1).
    variances : (3,) float64
        Variance along each axis, mm^2, descending.
    points : (N, 3) float64
        The cloud in the principal frame, mm.

    Sign rule
    ---------
    e3 (the least-variance axis: the normal of a disc) points towards the camera
    (``e3 . -center > 0``); e1 has a non-negative camera-x component (camera-y when e1 is
    perpendicular to x); e2 = e3 x e1, so (e1, e2, e3) is right-handed.
    """

    center: np.ndarray
    rotation: np.ndarray
    variances: np.ndarray
    points: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        """(3,) the least-variance axis e3 (towards the camera)."""
        return self.rotation[2]

    def to_camera(self, local: np.ndarray) -> np.ndarray:
        """Map (N, 3) principal-frame points back to the camera frame."""
        return np.asarray(local, dtype=np.float64) @ self.rotation + self.center


def standardize_pose(points: np.ndarray) -> Pose:
    """Centre a cloud and rotate it to its principal axes (see :class:`Pose` for the sign rule).

    Parameters
    ----------
    points : (N, 3) float
        Millimetres, camera frame; N >= 3.

    Returns
    -------
    Pose

    Raises
    ------
    MeasurementError
        Fewer than 3 points or non-finite coordinates.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) < 3:
        raise MeasurementError(f"standardize_pose needs at least 3 points, got {len(p)}")
    if not np.all(np.isfinite(p)):
        raise MeasurementError("standardize_pose: points contain NaN or inf")
    c = p.mean(0)
    q = p - c
    cov = q.T @ q / len(p)
    vals, vecs = np.linalg.eigh(cov)
    order = np.argsort(vals)[::-1]
    vals, vecs = vals[order], vecs[:, order]
    e1, e3 = vecs[:, 0], vecs[:, 2]
    if np.dot(e3, -c) < 0:
        e3 = -e3
    ref = 0 if abs(e1[0]) > 1e-9 else 1
    if e1[ref] < 0:
        e1 = -e1
    e2 = cross3(e3, e1)
    R = np.vstack([e1, e2, e3])
    return Pose(center=c, rotation=R, variances=np.maximum(vals, 0.0), points=q @ R.T)
