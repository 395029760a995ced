"""Interactive figures (plotly) and offscreen renders (pyvista, imported only when used).

One function per figure; each returns the figure (``plotly.graph_objects.Figure``) and shows or
writes nothing. This is the only package of sunkit that loads plotting libraries.
"""

from sunkit.plots.agreement import (
    MEASURED_COLOR,
    NEGATIVE_COLOR,
    POSITIVE_COLOR,
    PREDICTED_COLOR,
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
)
from sunkit.plots.images import overlay_masks, plot_depth, plot_image, plot_mask_overlay
from sunkit.plots.labels import overlay_labels, plot_capture_preview

__all__ = [
    "MEASURED_COLOR",
    "NEGATIVE_COLOR",
    "POSITIVE_COLOR",
    "PREDICTED_COLOR",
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
    "overlay_masks",
    "plot_mask_overlay",
    "plot_depth",
    "plot_image",
    "overlay_labels",
    "plot_capture_preview",
]
