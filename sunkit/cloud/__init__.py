"""Point clouds from RGB-D captures: back-projection, denoising, surface fits, fill and PCA pose.

numpy/scipy/OpenCV only (no torch). Points are ``(N, 3) float64`` millimetres in the camera frame
(x right, y down, z forward); pixel positions ``(u, v)`` have pixel centres at integer coordinates.
"""

from sunkit.cloud.cylinder import Cylinder, fit_cylinder
from sunkit.cloud.denoise import (
    DenoiseResult,
    denoise,
    depth_inliers,
    largest_cluster,
    remove_radius_outliers,
    remove_statistical_outliers,
    voxel_downsample,
)
from sunkit.cloud.fill import fill
from sunkit.cloud.height_surface import HeightSurface, fit_height_surface, fit_plane, orient_towards_camera
from sunkit.cloud.pose import Pose, standardize_pose
from sunkit.cloud.project import (
    back_project,
    mask_boundary_px,
    pixel_rays,
    polygon_boundary_px,
    touches_border,
    valid_depth,
)
from sunkit.cloud.robust import robust_scale

__all__ = [
    "DenoiseResult",
    "denoise",
    "depth_inliers",
    "largest_cluster",
    "remove_radius_outliers",
    "remove_statistical_outliers",
    "voxel_downsample",
    "fill",
    "Pose",
    "standardize_pose",
    "back_project",
    "mask_boundary_px",
    "pixel_rays",
    "polygon_boundary_px",
    "touches_border",
    "valid_depth",
    "Cylinder",
    "HeightSurface",
    "fit_cylinder",
    "fit_height_surface",
    "fit_plane",
    "orient_towards_camera",
    "robust_scale",
]
