"""See what was measured, in 3-D (plotly): the capture's cloud with the view's fitted geometry.

:func:`plot_measurement` draws a :class:`~sunkit.plots.measurement_scene.MeasurementScene`: the
capture's cloud around the head (in its colours; the disc surface tinted cyan, the disc edge
magenta), the outline points (green on the fitted model, orange off it), the fitted ellipse and
circle (front view) or the band's front and back boundary planes (side view), the head axis, the
diameter chord and the thickness. Everything is millimetres in the camera frame (x right, y down,
z forward). The figure is rotatable in JupyterLab; it starts from an oblique view from behind the
camera (up is -y, as in the image), never along ``x = y``.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

from sunkit.plots.measurement_scene import MeasurementScene, measurement_scene
from sunkit.plots.overlays import MASK_COLORS, OFF_MODEL_COLOR, ON_MODEL_COLOR, _ring

__all__ = ["MEASUREMENT_CAMERA", "plot_measurement"]

#: plotly scene camera: behind the camera, up-right of it, the image's up (-y) up
MEASUREMENT_CAMERA = {"eye": {"x": 1.05, "y": -0.9, "z": -1.95}, "up": {"x": 0.0, "y": -1.0, "z": 0.0},
                      "center": {"x": 0.0, "y": 0.0, "z": 0.0}}

_LINE_STYLE = {  # name -> (colour, width, dash)
    "ellipse": ("rgb(0,176,255)", 7, "solid"),
    "circle": ("rgb(190,190,190)", 3, "dash"),
    "band front plane": ("rgb(0,176,255)", 7, "solid"),
    "band back plane": ("rgb(255,64,129)", 7, "solid"),
    "head axis": ("rgb(213,0,0)", 8, "solid"),
    "diameter chord": ("rgb(41,98,255)", 9, "solid"),
    "thickness": ("rgb(255,214,0)", 10, "solid"),
}
_CLASS_NAMES = ("disc_surface", "disc_edge")
_TINT = 0.45  # share of the class colour in a mask point's colour


def _rgb(c) -> str:
    return f"rgb({int(c[0])},{int(c[1])},{int(c[2])})"


def _points_trace(pts: np.ndarray, colors, *, name: str, size: float, symbol: str = "circle",
                  legendrank: int = 1000) -> go.Scatter3d:
    return go.Scatter3d(
        x=pts[:, 0], y=pts[:, 1], z=pts[:, 2], mode="markers", name=name, legendrank=legendrank,
        marker={"size": size, "color": colors, "symbol": symbol, "line": {"width": 0}},
        hovertemplate=f"{name}<br>x %{{x:.1f}}, y %{{y:.1f}}, z %{{z:.1f}} mm<extra></extra>",
    )


def _cloud_traces(scene: MeasurementScene) -> list[go.Scatter3d]:
    cloud = scene.cloud
    if cloud is None or len(cloud) == 0:
        return []
    out = []
    bg = cloud.classes < 0
    if bg.any():
        name = "scene points" + (f" ({scene.n_cloud_outside} beyond the view left out)" if scene.n_cloud_outside else "")
        out.append(_points_trace(cloud.points_mm[bg], [_rgb(c) for c in cloud.colors[bg]], name=name, size=1.6,
                                 legendrank=1100))
    for k, cls in enumerate(_CLASS_NAMES):
        sel = cloud.classes == k
        if sel.any():
            tint = (1 - _TINT) * cloud.colors[sel].astype(float) + _TINT * np.asarray(MASK_COLORS[k], float)
            out.append(_points_trace(cloud.points_mm[sel], [_rgb(c) for c in np.round(tint)],
                                     name=f"{cls} points", size=2.2, legendrank=1050))
    return out


def _line_trace(name: str, pts: np.ndarray, *, closed: bool, hover: str) -> go.Scatter3d:
    color, width, dash = _LINE_STYLE[name]
    p = np.vstack([pts, pts[:1]]) if closed else pts
    return go.Scatter3d(
        x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="lines" if closed else "lines+markers", name=name,
        line={"color": color, "width": width, "dash": dash},
        marker={"size": 4, "color": color}, hovertemplate=f"{hover}<extra></extra>",
    )


def _disc_mesh(name: str, centre: np.ndarray, normal: np.ndarray, radius_mm: float, n: int = 72) -> go.Mesh3d:
    rim = _ring(centre, normal, radius_mm, n)
    v = np.vstack([centre[None], rim])
    i = np.zeros(n, dtype=int)
    j = np.arange(1, n + 1)
    k = np.roll(j, -1)
    return go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=i, j=j, k=k, name=f"{name} (disc)", legendgroup=name,
                     showlegend=False, color=_LINE_STYLE[name][0], opacity=0.22, hoverinfo="skip",
                     flatshading=True)


def plot_measurement(
    capture,
    masks,
    measurement,
    *,
    max_points: int = 20000,
    half_size_mm: float | None = None,
    title: str | None = None,
    height_px: int = 600,
    seed: int = 0,
) -> go.Figure:
    """A rotatable 3-D figure of one view's measurement: the cloud and everything the view fitted.

    Parameters
    ----------
    capture : sunkit.io.Capture or None
        The capture measured (colour ``(H, W, 3) uint8``, depth ``(H, W) uint16``); None draws the
        geometry alone.
    masks : array_like, shape (C, H, W), bool, or None
        Its class masks (class 0 ``disc_surface``, 1 ``disc_edge``).
    measurement : ViewMeasurement, MeasuredGeometry or path
        The view's measurement (``measure_view``'s result), its ``geometry``, or the run's
        ``OUT/geometry/<row>.json`` file.
    max_points : int, keyword-only
        Most cloud points drawn (seeded decimation; mask points first).
    half_size_mm : float, optional, keyword-only
        Half the side of the cube shown around the head (default: 1.5 head radii + 20 mm). Points
        beyond it (background, flying pixels metres away) are left out and counted in the legend.
    title : str, optional, keyword-only
        Default: plant, view and the measured numbers with their standard uncertainty; the flags
        on a second line.
    height_px : int, keyword-only
        Figure height in pixels.
    seed : int, keyword-only

    Returns
    -------
    plotly.graph_objects.Figure
        Scatter3d traces named ``scene points``, ``disc_surface points``, ``disc_edge points``,
        ``outline (on model)``, ``outline (off model)``, then those of the geometry the view has:
        ``ellipse``, ``circle``, ``band front plane``, ``band back plane`` (with a translucent
        Mesh3d disc each), ``head axis``, ``diameter chord``, ``thickness``. The scene's x, y and z
        ranges are the cube around the head, in mm, at one scale.
    """
    scene = measurement_scene(capture, masks, measurement, max_points=max_points, half_size_mm=half_size_mm,
                              seed=seed)
    fig = go.Figure(_cloud_traces(scene))
    for name, pts, color, symbol in (("outline (on model)", scene.outline_on_mm, ON_MODEL_COLOR, "circle"),
                                     ("outline (off model)", scene.outline_off_mm, OFF_MODEL_COLOR, "x")):
        if len(pts):
            fig.add_trace(_points_trace(pts, _rgb(color), name=f"{name}", size=3.2, symbol=symbol, legendrank=900))
    for name, pts in scene.curves.items():
        hover = {"ellipse": f"fitted ellipse: {scene.values_mm['diameter']:.1f} mm",
                 "circle": "least-squares circle"}.get(name, f"{name} (the band's boundary)")
        fig.add_trace(_line_trace(name, pts, closed=True, hover=hover))
        if name in scene.discs:
            fig.add_trace(_disc_mesh(name, *scene.discs[name]))
    for name, (a, b) in scene.segments.items():
        length = float(np.linalg.norm(b - a))
        hover = "head axis (out of the disc face)" if name == "head axis" else f"{name}: {length:.1f} mm"
        fig.add_trace(_line_trace(name, np.stack([a, b]), closed=False, hover=hover))
    if "head axis" in scene.segments:
        a, b = scene.segments["head axis"]
        d = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
        fig.add_trace(go.Cone(x=[b[0]], y=[b[1]], z=[b[2]], u=[d[0]], v=[d[1]], w=[d[2]], sizemode="absolute",
                              sizeref=0.08 * scene.half_size_mm, anchor="tail", showscale=False,
                              colorscale=[[0, _LINE_STYLE["head axis"][0]], [1, _LINE_STYLE["head axis"][0]]],
                              name="head axis (tip)", legendgroup="head axis", showlegend=False, hoverinfo="skip"))
    text = title if title is not None else scene.title
    if title is None and scene.flags:
        text += f"<br><sup>flags: {', '.join(scene.flags)}</sup>"
    rng = scene.ranges_mm
    axes = {f"{ax}axis": {"title": {"text": f"{ax} (mm)"}, "range": rng[i].tolist(), "autorange": False,
                          "backgroundcolor": "rgb(245,245,245)", "gridcolor": "white"}
            for i, ax in enumerate("xyz")}
    fig.update_layout(
        title={"text": text, "x": 0.02, "xanchor": "left"}, height=int(height_px), template="plotly_white",
        scene={**axes, "aspectmode": "cube", "camera": MEASUREMENT_CAMERA, "dragmode": "orbit",
               "domain": {"x": [0.24, 1.0], "y": [0.0, 1.0]}},
        legend={"x": 0.0, "y": 0.95, "xanchor": "left", "bgcolor": "rgba(255,255,255,0.7)",
                "itemsizing": "constant", "font": {"size": 11}},
        margin={"l": 10, "r": 10, "b": 10, "t": 70 if "<br>" in text else 50},
    )
    return fig
