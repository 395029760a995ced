"""The plain point-cloud pipeline, as a reference for ablations and the performance benchmark.

``measure_view_plain``: 2 px mask erosion, back-projection, statistical outlier removal, PCA,
convex-hull maximum diameter in the principal plane (front), 1-99 % extent along the
least-variance axis (side). ``plain_open3d_chain``: back-projection, Open3D ``voxel_down_sample``,
``remove_statistical_outlier`` and PCA (the timing reference of ``benchmarks/bench_measure.py``).
"""

from __future__ import annotations

import numpy as np

from sunkit.cloud.denoise import remove_statistical_outliers
from sunkit.cloud.pose import standardize_pose
from sunkit.cloud.project import back_project
from sunkit.errors import MeasurementError, ValidationError
from sunkit.measure.diameter import hull_diameter
from sunkit.measure.results import ViewMeasurement

__all__ = ["measure_view_plain", "plain_open3d_chain"]


def measure_view_plain(
    capture, masks: np.ndarray, *, view: str, erode_px: int = 2, sor_k: int = 20, sor_std: float = 2.0
) -> ViewMeasurement:
    """The plain pipeline of issue 4 for one capture (see module docstring).

    Parameters
    ----------
    capture : sunkit.io.Capture
    masks : (C >= 2, H, W) bool
    view : {"front", "side"}, keyword-only
    erode_px, sor_k, sor_std : keyword-only
        Mask erosion and statistical outlier removal parameters.

    Returns
    -------
    ViewMeasurement
        ``status="failed"`` when a region has fewer than 10 points.
    """
    if view not in ("front", "side"):
        raise ValidationError(f"measure_view_plain: view must be 'front' or 'side', got {view!r}")
    cls = 0 if view == "front" else 1
    pid = "" if capture.plant_id is None else str(capture.plant_id)
    pts = back_project(capture.depth_mm(), np.asarray(masks[cls], bool), capture.intrinsics, erode_px=erode_px)
    try:
        if len(pts) < 10:
            raise MeasurementError(f"only {len(pts)} points in the region")
        pts = pts[remove_statistical_outliers(pts, k=sor_k, std_ratio=sor_std)]
        pose = standardize_pose(pts)
        diameter = hull_diameter(pose.points[:, :2])
        thickness = float("nan")
        if view == "side":
            t = pose.points[:, 2]
            thickness = float(np.percentile(t, 99) - np.percentile(t, 1))
    except MeasurementError as e:
        return ViewMeasurement(pid, view, status="failed", error=str(e), method="plain")
    return ViewMeasurement(pid, view, diameter_mm=diameter, thickness_mm=thickness, n_points=len(pts), method="plain")


def plain_open3d_chain(depth_mm: np.ndarray, mask: np.ndarray, intrinsics, *, voxel_mm: float = 1.0,
                       nb_neighbors: int = 20, std_ratio: float = 2.0):
    """Back-projection, Open3D voxel_down_sample, remove_statistical_outlier and PCA.

    Returns
    -------
    Pose
        PCA pose of the cleaned cloud.
    """
    import open3d as o3d

    pts = back_project(depth_mm, mask, intrinsics)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pc = pc.voxel_down_sample(voxel_mm)
    pc, _ = pc.remove_statistical_outlier(nb_neighbors=nb_neighbors, std_ratio=std_ratio)
    return standardize_pose(np.asarray(pc.points))
