"""Images of a capture (plotly): segmentation masks over the colour image, the depth map."""

from __future__ import annotations

import base64
import io
from collections.abc import Sequence

import numpy as np
import plotly.graph_objects as go
from PIL import Image

from sunkit.errors import ValidationError

__all__ = ["MASK_COLORS", "overlay_masks", "plot_mask_overlay", "plot_depth", "plot_image"]


def _png_source(rgb: np.ndarray) -> str:
    """A data URI of the image as PNG: far smaller in a notebook or report than the pixel array."""
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG", optimize=False)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


#: RGB per class: 0 disc_surface (yellow-orange), 1 disc_edge (magenta), then extras
MASK_COLORS = ((255, 170, 0), (230, 0, 200), (0, 200, 255), (0, 220, 90))
_DEFAULT_NAMES = ("disc_surface", "disc_edge")


def overlay_masks(color, masks, *, alpha: float = 0.45, colors: Sequence[Sequence[int]] = MASK_COLORS) -> np.ndarray:
    """Blend class masks into a colour image.

    Parameters
    ----------
    color : array_like, shape (H, W, 3), uint8
        RGB image.
    masks : array_like, shape (C, H, W) or (H, W), bool
        One mask per class (class 0 disc_surface, 1 disc_edge); later classes are drawn on top.
    alpha : float in [0, 1], keyword-only
        Opacity of the mask colour.
    colors : sequence of RGB triples, keyword-only
        Colour per class (cycled).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
    """
    img = np.asarray(color)
    mk = np.asarray(masks, dtype=bool)
    if mk.ndim == 2:
        mk = mk[None]
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValidationError(f"color: expected an (H, W, 3) uint8 image, got shape {img.shape} dtype {img.dtype}")
    if mk.ndim != 3 or mk.shape[1:] != img.shape[:2]:
        raise ValidationError(f"masks: expected (C, {img.shape[0]}, {img.shape[1]}) bool, got shape {mk.shape}")
    if not 0.0 <= alpha <= 1.0:
        raise ValidationError(f"alpha: expected a value in [0, 1], got {alpha}")
    out = img.astype(np.float64)
    for k in range(mk.shape[0]):
        rgb = np.asarray(colors[k % len(colors)], dtype=np.float64)
        sel = mk[k]
        out[sel] = (1.0 - alpha) * out[sel] + alpha * rgb
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def plot_mask_overlay(
    color,
    masks,
    *,
    class_names: Sequence[str] | None = None,
    alpha: float = 0.45,
    colors: Sequence[Sequence[int]] = MASK_COLORS,
    title: str | None = None,
) -> go.Figure:
    """The colour image with the class masks blended in, plus a legend entry per class.

    Parameters
    ----------
    color : array_like, shape (H, W, 3), uint8
    masks : array_like, shape (C, H, W), bool
    class_names : sequence of str, optional, keyword-only
        Default ``disc_surface, disc_edge, class 2, ...``.
    alpha, colors : keyword-only
        As :func:`overlay_masks`.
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
    blended = overlay_masks(color, mk, alpha=alpha, colors=colors)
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
        xaxis={"showgrid": False, "range": [-0.5, w - 0.5], "title": {"text": "u (px)"}},
        yaxis={"showgrid": False, "range": [h - 0.5, -0.5], "scaleanchor": "x", "title": {"text": "v (px)"}},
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
        xaxis={"range": [-0.5, w - 0.5], "title": {"text": "u (px)"}, "showgrid": False},
        yaxis={"range": [h - 0.5, -0.5], "scaleanchor": "x", "title": {"text": "v (px)"}, "showgrid": False},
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
