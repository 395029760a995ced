"""Label polygons over a capture (plotly): colour, depth and label overlay side by side."""

from __future__ import annotations

import cv2
import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from sunkit.io import read_labels
from sunkit.plots.overlays import MASK_COLORS

__all__ = ["overlay_labels", "plot_capture_preview"]


def overlay_labels(color: np.ndarray, instances: list, *, fill_alpha: float = 0.2) -> np.ndarray:
    """Label polygons outlined on a colour image (class 0 cyan, 1 magenta, as
    :func:`sunkit.plots.overlay_masks`), with a light tint inside.

    Parameters
    ----------
    color : (H, W, 3) uint8
        RGB image.
    instances : list of LabelInstance
        The polygons (normalised image coordinates) and their classes.
    fill_alpha : float in [0, 1], keyword-only
        Opacity of the tint inside the polygons (0: outlines only).

    Returns
    -------
    (H, W, 3) uint8
        A copy of ``color`` with the polygons drawn.
    """
    h, w = color.shape[:2]
    out = color.copy()
    t = max(1, int(round(max(h, w) / 320)))
    for cls in sorted({int(i.cls) for i in instances}):
        polys = [np.rint(i.pixels(h, w) - 0.5).astype(np.int32) for i in instances if int(i.cls) == cls]
        c = np.array(MASK_COLORS[cls % len(MASK_COLORS)], np.float64)
        if fill_alpha > 0:
            fill = np.zeros((h, w), np.uint8)
            cv2.fillPoly(fill, polys, 1)
            m = fill.astype(bool)
            out[m] = np.clip((1 - fill_alpha) * out[m] + fill_alpha * c, 0, 255).astype(np.uint8)
        cv2.polylines(out, polys, True, (20, 20, 20), t + 2, lineType=cv2.LINE_AA)
        cv2.polylines(out, polys, True, tuple(int(x) for x in c), t, lineType=cv2.LINE_AA)
    return out


def plot_capture_preview(capture, labels=None, *, title: str | None = None) -> go.Figure:
    """Colour, depth and label overlay of one capture side by side.

    Parameters
    ----------
    capture : sunkit.io.Capture
        colour (H, W, 3) uint8, depth (H, W) uint16.
    labels : list of LabelInstance, str, Path or None
        Label instances, or a YOLO-seg file to read; None shows the colour image again.
        Outlined by :func:`overlay_labels`.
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
    fig = make_subplots(rows=1, cols=3, subplot_titles=("colour", "depth (mm)", "labels: disc_surface (cyan) / disc_edge (magenta)"),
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
