"""Label polygons over a capture (plotly): colour, depth and label overlay side by side."""

from __future__ import annotations

import cv2
import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from sunkit.io import read_labels

__all__ = ["overlay_labels", "plot_capture_preview"]

_CLASS_RGB = {0: (255, 60, 200), 1: (0, 220, 255)}


def overlay_labels(color: np.ndarray, instances: list, *, alpha: float = 0.45) -> np.ndarray:
    """Label polygons filled into a colour image (class 0 magenta, 1 cyan) and outlined.

    Parameters
    ----------
    color : (H, W, 3) uint8
        RGB image.
    instances : list of LabelInstance
        The polygons (normalised image coordinates) and their classes.
    alpha : float in [0, 1], keyword-only
        Opacity of the fill.

    Returns
    -------
    (H, W, 3) uint8
        A blended copy of ``color``.
    """
    h, w = color.shape[:2]
    out = color.copy()
    for cls in sorted({int(i.cls) for i in instances}):
        polys = [np.rint(i.pixels(h, w) - 0.5).astype(np.int32) for i in instances if int(i.cls) == cls]
        fill = np.zeros((h, w), np.uint8)
        cv2.fillPoly(fill, polys, 1)
        c = np.array(_CLASS_RGB.get(cls, (255, 255, 0)), np.float64)
        m = fill.astype(bool)
        out[m] = np.clip((1 - alpha) * out[m] + alpha * c, 0, 255).astype(np.uint8)
        cv2.polylines(out, polys, True, tuple(int(x) for x in c), 1)
    return out


def plot_capture_preview(capture, labels=None, *, title: str | None = None) -> go.Figure:
    """Colour, depth and label overlay of one capture side by side.

    Parameters
    ----------
    capture : sunkit.io.Capture
        colour (H, W, 3) uint8, depth (H, W) uint16.
    labels : list of LabelInstance, str, Path or None
        Label instances, or a YOLO-seg file to read; None shows the colour image again.
    title : str or None, keyword-only
        Figure title (default: the capture's plant id and view).

    Returns
    -------
    plotly.graph_objects.Figure
    """
    if labels is not None and not isinstance(labels, list):
        labels = read_labels(labels)
    depth_mm = capture.depth_mm()
    z = np.where(depth_mm > 0, depth_mm, np.nan)
    over = overlay_labels(capture.color, labels or [])
    fig = make_subplots(rows=1, cols=3, subplot_titles=("colour", "depth (mm)", "labels: disc_surface / disc_edge"),
                        horizontal_spacing=0.03)
    fig.add_trace(go.Image(z=capture.color), row=1, col=1)
    fig.add_trace(go.Heatmap(z=z, colorscale="Viridis", colorbar={"title": "mm", "len": 0.8}), row=1, col=2)
    fig.add_trace(go.Image(z=over), row=1, col=3)
    fig.update_yaxes(autorange="reversed", row=1, col=2)
    for c in (1, 2, 3):
        fig.update_xaxes(showticklabels=False, row=1, col=c, scaleanchor=f"y{'' if c == 1 else c}")
        fig.update_yaxes(showticklabels=False, row=1, col=c)
    name = title or " ".join(str(x) for x in (capture.plant_id, capture.view) if x)
    fig.update_layout(title=name or None, height=360, width=1150, margin={"l": 10, "r": 10, "t": 50, "b": 10})
    return fig
