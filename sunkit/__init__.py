"""sunkit: non-contact phenotyping of sunflower heads from RGB-D captures.

sunkit measures the disc **diameter** and the rim (disc-edge) **thickness** of each plant from a
depth camera's colour and depth frames: instance segmentation of the disc surface and the disc edge
(MBLA-YOLO, :mod:`sunkit.seg`), the masks mapped into the point cloud (:mod:`sunkit.cloud`),
measurement per view and fusion per plant (:mod:`sunkit.measure`), agreement statistics
(:mod:`sunkit.stats`), figures (:mod:`sunkit.plots`), the batch runner (:mod:`sunkit.batch`) and the
``sunkit`` command (:mod:`sunkit.cli`). Files in and out follow the data contract,
``data_manifests/CONTRACT.md`` (:mod:`sunkit.io` reads and checks them); :mod:`sunkit.synth` makes
synthetic scenes with exact truth.

Units, frames and shapes, everywhere in the package:

| quantity | convention |
|---|---|
| lengths (clouds, measurements) | millimetres; names carry units: ``depth_mm``, ``diameter_mm``, ``voxel_mm``, ``tilt_deg``, ``_px`` |
| camera frame | x right, y down, z forward (OpenCV / Open3D / RealSense) |
| points | ``(N, 3) float64``, mm, camera frame |
| colour image | ``(H, W, 3) uint8``, RGB |
| depth image | ``(H, W) uint16``, sensor units; metres = value x ``depth_scale``; 0 = no measurement |
| masks | ``(C, H, W) bool``; class 0 ``disc_surface``, class 1 ``disc_edge`` |
| polygons | ``(K, 2) float64``, normalised to [0, 1] by width and height |
| boxes | ``xyxy``, pixels |
| pixel grid | pixel ``i`` spans ``[i, i+1)``, its centre at ``i + 0.5`` |

Heavy dependencies (torch, open3d, plotly) load only in the subpackages that need them.
"""

import os as _os

# Open3D prints a WebVisualizer banner into every notebook cell that first imports it; sunkit never
# uses that visualizer (set before any submodule imports open3d; a user's own setting wins)
_os.environ.setdefault("OPEN3D_DISABLE_WEB_VISUALIZER", "true")

__version__ = "0.1.0"
