"""The data contract (``data_manifests/CONTRACT.md``): captures, intrinsics, labels and manifests.

Imports from other tools: COCO annotations (:mod:`sunkit.io.coco`) and RealSense recordings
(:mod:`sunkit.io.realsense`, which needs pyrealsense2).

Shapes and units: colour (H, W, 3) uint8 RGB; depth (H, W) uint16 sensor units (metres = value x
``depth_scale``); masks (C, H, W) bool; polygons (K, 2) float64 normalised to [0, 1].
"""

from sunkit.io.capture import Capture, read_capture, read_color, read_depth, write_capture
from sunkit.io.coco import CocoImport, import_coco, labels_to_coco, read_coco
from sunkit.io.intrinsics import Intrinsics, read_intrinsics, write_intrinsics
from sunkit.io.labels import (
    CLASS_NAMES,
    LabelInstance,
    format_labels,
    mask_outlines_px,
    merge_fragments,
    outline_masks,
    polygons_from_mask,
    rasterize_labels,
    rasterize_polygons,
    read_labels,
    write_labels,
)
from sunkit.io.manifest import (
    PATH_COLUMNS,
    REQUIRED_SAMPLE_COLUMNS,
    SPLITS,
    TRAITS,
    VIEWS,
    read_measurements,
    read_samples,
    write_samples,
)
from sunkit.io.realsense import RealsenseImport, import_realsense

__all__ = [
    "CLASS_NAMES",
    "Capture",
    "CocoImport",
    "Intrinsics",
    "LabelInstance",
    "PATH_COLUMNS",
    "REQUIRED_SAMPLE_COLUMNS",
    "RealsenseImport",
    "SPLITS",
    "TRAITS",
    "VIEWS",
    "format_labels",
    "import_coco",
    "import_realsense",
    "labels_to_coco",
    "merge_fragments",
    "polygons_from_mask",
    "mask_outlines_px",
    "outline_masks",
    "rasterize_labels",
    "rasterize_polygons",
    "read_capture",
    "read_coco",
    "read_color",
    "read_depth",
    "read_intrinsics",
    "read_labels",
    "read_measurements",
    "read_samples",
    "write_capture",
    "write_intrinsics",
    "write_labels",
    "write_samples",
]
