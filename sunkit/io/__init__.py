"""The data contract (``data_manifests/CONTRACT.md``): captures, intrinsics, labels and manifests.

Shapes and units: colour (H, W, 3) uint8 RGB; depth (H, W) uint16 sensor units (metres = value x
``depth_scale``); masks (C, H, W) bool; polygons (K, 2) float64 normalised to [0, 1].
"""

from sunkit.io.capture import Capture, read_capture, read_color, read_depth, write_capture
from sunkit.io.intrinsics import Intrinsics, read_intrinsics, write_intrinsics
from sunkit.io.labels import (
    CLASS_NAMES,
    LabelInstance,
    format_labels,
    merge_fragments,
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

__all__ = [
    "CLASS_NAMES",
    "Capture",
    "Intrinsics",
    "LabelInstance",
    "PATH_COLUMNS",
    "REQUIRED_SAMPLE_COLUMNS",
    "SPLITS",
    "TRAITS",
    "VIEWS",
    "format_labels",
    "merge_fragments",
    "polygons_from_mask",
    "rasterize_labels",
    "rasterize_polygons",
    "read_capture",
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
