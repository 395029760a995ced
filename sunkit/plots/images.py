"""Images of a capture (plotly): segmentation mask outlines on the colour image, the depth map."""

from __future__ import annotations

import base64
from collections.abc import Sequence

import numpy as np
import plotly.graph_objects as go

from sunkit.errors import ValidationError
from sunkit.plots.overlays import MASK_COLORS, overlay_masks, png_bytes

__all__ = ["plot_mask_overlay", "plot_depth", "plot_image"]


def _png_source(rgb: np.ndarray) -> str:
    """A data URI of the image as PNG: far smaller in a notebook or report than the pixel array."""
    return "data:image/png;base64," + base64.b64encode(png_bytes(rgb)).decode("ascii")


_DEFAULT_NAMES = ("disc_surface", "disc_edge")


def plot_mask_overlay(
    color,
    masks,
    *,
    class_names: Sequence[str] | None = None,
    thickness_px: int | None = None,
    fill_alpha: float = 0.0,
    colors: Sequence[Sequence[int]] = MASK_COLORS,
    title: str | None = None,
) -> go.Figure:
    """The colour image with the class masks outlined (:func:`sunkit.plots.overlay_masks`), plus a
    legend entry per class.

    Parameters
    ----------
    color : array_like, shape (H, W, 3), uint8
    masks : array_like, shape (C, H, W), bool
    class_names : sequence of str, optional, keyword-only
        Default ``disc_surface, disc_edge, class 2, ...``.
    thickness_px, fill_alpha, colors : keyword-only
        As :func:`sunkit.plots.overlay_masks` (default: outlines only, disc surface cyan, disc edge
        magenta).
    title : str, optional, keyword-only

    Returns
    -------
    plotly.graph_objects.Figure
        An Image trace (pixel coordinates, y down) and one legend-only marker trace per class whose
        name carries the mask area in pixels.
    """
    mk = np.asarray(masks, dtype=bool)
    if mk.ndim == 2:
        mk = mk[None]
    blended = overlay_masks(color, mk, thickness_px=thickness_px, fill_alpha=fill_alpha, colors=colors)
    names = list(class_names) if class_names is not None else [
        _DEFAULT_NAMES[k] if k < len(_DEFAULT_NAMES) else f"class {k}" for k in range(mk.shape[0])
    ]
    if len(names) != mk.shape[0]:
        raise ValidationError(f"class_names: expected {mk.shape[0]} names, got {len(names)}")
    fig = go.Figure(go.Image(source=_png_source(blended), name="image",
                             hovertemplate="u %{x}, v %{y}<extra></extra>"))
    for k, name in enumerate(names):
        r, g, b = colors[k % len(colors)]
        fig.add_trace(go.Scatter(
            x=[None], y=[None], mode="markers", name=f"{name} ({int(mk[k].sum())} px)",
            marker={"size": 12, "symbol": "square", "color": f"rgb({r},{g},{b})"}, showlegend=True,
        ))
    h, w = blended.shape[:2]
    fig.update_layout(
        title=title or "segmentation overlay", template="plotly_white",
        xaxis={"showgrid": False, "range": [-0.5, w - 0.5], "title": {"text": "u (px)"}, "constrain": "domain"},
        yaxis={"showgrid": False, "range": [h - 0.5, -0.5], "scaleanchor": "x", "title": {"text": "v (px)"},
               "constrain": "domain"},
        legend={"orientation": "h"}, margin={"l": 10, "r": 10, "b": 10, "t": 50},
    )
    return fig


def plot_depth(depth_mm, *, title: str | None = None, zmax_mm: float | None = None,
               max_side_px: int = 480) -> go.Figure:
    """The depth map as a heatmap in mm; pixels without a measurement (0 or NaN) are left blank.

    Parameters
    ----------
    depth_mm : array_like, shape (H, W), float (mm)
        E.g. ``Capture.depth_mm()``.
    title : str, optional, keyword-only
    zmax_mm : float, optional, keyword-only
        Upper end of the colour scale (default: the 99th percentile of valid depths), so that a few
        far background pixels do not flatten the head.
    max_side_px : int, keyword-only
        Show every k-th pixel so that the longer side has at most this many (keeps notebooks and
        reports small); axes stay in full-resolution pixel coordinates.

    Returns
    -------
    plotly.graph_objects.Figure
        One Heatmap trace (y down, as the image, float32); hover shows u, v and depth.
    """
    d = np.asarray(depth_mm, dtype=np.float64)
    if d.ndim != 2:
        raise ValidationError(f"depth_mm: expected an (H, W) array, got shape {d.shape}")
    valid = np.isfinite(d) & (d > 0)
    h, w = d.shape
    step = max(1, int(np.ceil(max(h, w) / max(int(max_side_px), 1))))
    z = np.where(valid, d, np.nan)[::step, ::step].astype(np.float32)
    zmax = zmax_mm if zmax_mm is not None else (float(np.percentile(d[valid], 99)) if valid.any() else 1.0)
    zmin = float(d[valid].min()) if valid.any() else 0.0
    fig = go.Figure(go.Heatmap(
        z=z, x=np.arange(0, w, step), y=np.arange(0, h, step), colorscale="Viridis", zmin=zmin, zmax=max(zmax, zmin + 1e-6), colorbar={"title": {"text": "mm"}},
        hovertemplate="u %{x}, v %{y}<br>depth %{z:.1f} mm<extra></extra>",
    ))
    fig.update_layout(
        title=title or f"depth ({int(valid.sum())} of {h * w} pixels measured)", template="plotly_white",
        xaxis={"range": [-0.5, w - 0.5], "title": {"text": "u (px)"}, "showgrid": False, "constrain": "domain"},
        yaxis={"range": [h - 0.5, -0.5], "scaleanchor": "x", "title": {"text": "v (px)"}, "showgrid": False,
               "constrain": "domain"},
        margin={"l": 10, "r": 10, "b": 10, "t": 50},
    )
    return fig


def plot_image(image, *, title: str | None = None) -> go.Figure:
    """An RGB image (e.g. a :func:`sunkit.plots.screenshot_cloud` render) in pixel coordinates.

    Parameters
    ----------
    image : array_like, shape (H, W, 3), uint8
    title : str, optional, keyword-only

    Returns
    -------
    plotly.graph_objects.Figure
        One Image trace.
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValidationError(f"image: expected an (H, W, 3) uint8 image, got shape {img.shape} dtype {img.dtype}")
    fig = go.Figure(go.Image(source=_png_source(img), hovertemplate="u %{x}, v %{y}<extra></extra>"))
    fig.update_layout(title=title, template="plotly_white", margin={"l": 10, "r": 10, "b": 10, "t": 50},
                      xaxis={"showgrid": False, "visible": False}, yaxis={"showgrid": False, "visible": False})
    return fig
