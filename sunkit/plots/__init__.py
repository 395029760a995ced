"""Interactive figures (plotly), pyvista scenes (imported only when used) and quality-control images.

One function per figure; each returns the figure (``plotly.graph_objects.Figure``) and shows or
writes nothing, except :func:`write_overlays` (PNG files) and a ``screenshot=`` path. This is the
only package of sunkit that loads plotting libraries.

- agreement with the reference: :func:`plot_along_id`, :func:`plot_residuals_3d`,
  :func:`plot_predicted_vs_measured`, :func:`plot_bland_altman`, :func:`plot_interval_errors`;
- clouds of the pipeline's stages: :func:`plot_cloud`, :func:`plot_cloud_stages`,
  :func:`plot_pca_frame`, :func:`screenshot_cloud`;
- what a view measured, in 3-D: :func:`plot_measurement` (plotly), :func:`plot_measurement_pyvista`;
- images: :func:`plot_mask_overlay`, :func:`plot_depth`, :func:`plot_image`,
  :func:`plot_capture_preview`, and the quality-control pictures :func:`overlay_masks` (mask
  outlines), :func:`draw_geometry` (the measured outline and fit on the image),
  :func:`qc_thumbnail`, :func:`write_overlay` / :func:`write_overlays` and a run's thumbnails
  :func:`run_thumbnails`.
"""

from sunkit.plots.agreement import (
    MEASURED_COLOR,
    NEGATIVE_COLOR,
    POSITIVE_COLOR,
    PREDICTED_COLOR,
    RESIDUALS_CAMERA,
    order_intervals,
    plot_along_id,
    plot_bland_altman,
    plot_interval_errors,
    plot_predicted_vs_measured,
    plot_residuals_3d,
)
from sunkit.plots.clouds import (
    plot_cloud,
    plot_cloud_stages,
    plot_pca_frame,
    screenshot_cloud,
    subsample_points,
    view_box,
)
from sunkit.plots.images import plot_depth, plot_image, plot_mask_overlay
from sunkit.plots.labels import overlay_labels, plot_capture_preview
from sunkit.plots.measurement import MEASUREMENT_CAMERA, plot_measurement
from sunkit.plots.measurement_pyvista import jupyter_backend, plot_measurement_pyvista
from sunkit.plots.measurement_scene import MeasurementScene, measurement_scene
from sunkit.plots.overlays import (
    MASK_COLORS,
    draw_geometry,
    draw_legend,
    overlay_masks,
    png_bytes,
    project_points,
    qc_thumbnail,
    write_overlay,
    write_overlays,
)
from sunkit.plots.qc import ViewThumbnail, read_run_provenance, run_thumbnails
from sunkit.plots.uncertainty import plot_uncertainty

__all__ = [
    "MEASURED_COLOR",
    "NEGATIVE_COLOR",
    "POSITIVE_COLOR",
    "PREDICTED_COLOR",
    "RESIDUALS_CAMERA",
    "order_intervals",
    "plot_along_id",
    "plot_bland_altman",
    "plot_interval_errors",
    "plot_predicted_vs_measured",
    "plot_residuals_3d",
    "plot_cloud",
    "plot_cloud_stages",
    "plot_pca_frame",
    "screenshot_cloud",
    "subsample_points",
    "view_box",
    "plot_mask_overlay",
    "plot_depth",
    "plot_image",
    "overlay_labels",
    "plot_capture_preview",
    "MEASUREMENT_CAMERA",
    "plot_measurement",
    "jupyter_backend",
    "plot_measurement_pyvista",
    "MeasurementScene",
    "measurement_scene",
    "MASK_COLORS",
    "draw_geometry",
    "draw_legend",
    "overlay_masks",
    "png_bytes",
    "project_points",
    "qc_thumbnail",
    "write_overlay",
    "write_overlays",
    "ViewThumbnail",
    "read_run_provenance",
    "run_thumbnails",
    "plot_uncertainty",
]
