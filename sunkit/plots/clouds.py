"""Point clouds of the pipeline stages: plotly (interactive) and pyvista (offscreen screenshots).

Points are ``(N, 3) float64`` in mm in the camera frame (x right, y down, z forward) unless a stage is
already in the PCA frame. Plotly figures show the camera frame as it is seen from just beside the
camera: the view looks along +z with y down, slightly from above and right so that depth shows, and
the picture matches the colour image. By default a figure shows the cloud's neighbourhood only
(:func:`view_box`): flying pixels metres behind the head would otherwise squash it to a line.
Large clouds are randomly subsampled for plotly (``max_points``, seeded); use
:func:`screenshot_cloud` (pyvista, imported only when called) to render millions of points to an
image.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from sunkit.errors import ValidationError

__all__ = [
    "view_box",
    "subsample_points",
    "plot_cloud",
    "plot_cloud_stages",
    "plot_pca_frame",
    "screenshot_cloud",
]

AXIS_COLORS = ("#d62728", "#2ca02c", "#1f4fd6")  # first, second, third principal axis
_CAMERA = {"eye": {"x": 0.6, "y": -0.65, "z": -2.6}, "up": {"x": 0.0, "y": -1.0, "z": 0.0}}
_VIEW_SCALE = 1.25  # the view box: this many times the 2-98 % half-extent of the widest axis


def _points(points_mm, name: str = "points_mm") -> np.ndarray:
    pts = np.asarray(points_mm, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValidationError(f"{name}: expected an (N, 3) array in mm, got shape {pts.shape}")
    return pts


def _colors(colors, n: int) -> np.ndarray | None:
    if colors is None:
        return None
    c = np.asarray(colors)
    if c.shape != (n, 3):
        raise ValidationError(f"colors: expected ({n}, 3) RGB (uint8 or float in [0, 1]), got shape {c.shape}")
    if c.dtype.kind == "f":
        c = np.clip(np.round(c * 255.0), 0, 255)
    return c.astype(np.uint8)


def subsample_points(points_mm, *, max_points: int, seed: int = 0) -> np.ndarray:
    """Indices of a random subsample of at most ``max_points`` points (all, in order, when fewer).

    Returns
    -------
    ndarray, shape (M,), int64
        Sorted indices into ``points_mm``.
    """
    n = _points(points_mm).shape[0]
    if max_points < 1:
        raise ValidationError(f"max_points: expected >= 1, got {max_points}")
    if n <= max_points:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size=max_points, replace=False))


def view_box(points_mm, *, scale: float = _VIEW_SCALE, min_half_mm: float = 10.0) -> tuple[np.ndarray, float]:
    """A cube around the bulk of a cloud, robust to outliers (flying pixels, far background).

    Parameters
    ----------
    points_mm : array_like, shape (N, 3), float (mm), N >= 1
    scale : float, keyword-only
        Half-side of the cube as a multiple of the widest axis's half 2-98 % extent.
    min_half_mm : float, keyword-only
        Smallest half-side.

    Returns
    -------
    centre_mm : ndarray, shape (3,), float64
        The points' median.
    half_size_mm : float
        Half the cube's side, mm.
    """
    pts = _points(points_mm)
    if pts.shape[0] == 0:
        raise ValidationError("points_mm: expected at least one point, got none")
    centre = np.median(pts, axis=0)
    lo, hi = np.percentile(pts, [2.0, 98.0], axis=0)
    return centre, max(float(scale) * float(np.max(hi - lo)) / 2.0, float(min_half_mm))


def _inside(pts: np.ndarray, box: tuple[np.ndarray, float] | None) -> np.ndarray:
    if box is None:
        return np.ones(pts.shape[0], dtype=bool)
    return np.all(np.abs(pts - box[0]) <= box[1], axis=1)


def _cloud_trace(pts: np.ndarray, colors: np.ndarray | None, *, name: str, marker_size: float,
                 max_points: int, seed: int, color: str | None = None,
                 box: tuple[np.ndarray, float] | None = None,
                 crange: tuple[float, float] | None = None) -> go.Scatter3d:
    keep = _inside(pts, box)
    n_out = int((~keep).sum())
    inside = np.flatnonzero(keep)
    idx = inside[subsample_points(pts[inside], max_points=max_points, seed=seed)]
    p = pts[idx]
    if colors is not None:
        c = colors[idx]
        marker_color = [f"rgb({r},{g},{b})" for r, g, b in c]
    else:
        marker_color = color if color is not None else p[:, 2]
    marker = {"size": marker_size, "color": marker_color}
    if colors is None and color is None:
        marker.update(colorscale="Viridis", colorbar={"title": {"text": "z (mm)"}, "len": 0.5})
        if crange is not None:  # one colour scale for every stage
            marker.update(cmin=crange[0], cmax=crange[1])
    label = name if idx.size == pts.shape[0] else f"{name} ({idx.size} of {pts.shape[0]})"
    if n_out:
        label += f", {n_out} beyond the view left out"
    return go.Scatter3d(
        x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="markers", name=label, marker=marker,
        hovertemplate="x %{x:.1f}<br>y %{y:.1f}<br>z %{z:.1f} mm<extra></extra>",
    )


def _scene(camera_view: bool, box: tuple[np.ndarray, float] | None = None) -> dict:
    scene = {
        "aspectmode": "data",
        "xaxis": {"title": {"text": "x (mm)"}},
        "yaxis": {"title": {"text": "y (mm)"}},
        "zaxis": {"title": {"text": "z (mm)"}},
    }
    if box is not None:
        centre, half = box
        for i, ax in enumerate("xyz"):
            scene[f"{ax}axis"]["range"] = [float(centre[i] - half), float(centre[i] + half)]
        scene["aspectmode"] = "cube"
    if camera_view:
        scene["camera"] = _CAMERA
    return scene


def _box_of(clouds: list[np.ndarray], clip: bool) -> tuple[np.ndarray, float] | None:
    nonempty = [c for c in clouds if c.shape[0]]
    return view_box(np.concatenate(nonempty)) if clip and nonempty else None


def plot_cloud(
    points_mm,
    *,
    colors=None,
    name: str = "points",
    title: str | None = None,
    max_points: int = 30000,
    marker_size: float = 1.5,
    seed: int = 0,
    camera_view: bool = True,
    clip: bool = True,
    height_px: int = 600,
) -> go.Figure:
    """One point cloud as an interactive 3-D scatter.

    Parameters
    ----------
    points_mm : array_like, shape (N, 3), float (mm)
    colors : array_like, shape (N, 3), optional, keyword-only
        RGB per point, uint8 or float in [0, 1]; default colours by z (depth).
    name, title : str, keyword-only
    max_points : int, keyword-only
        Random subsample (seeded) above this many points; the trace name says so.
    marker_size : float, keyword-only
    seed : int, keyword-only
    camera_view : bool, keyword-only
        Start from (just beside) the camera's viewpoint (looking along +z, y down).
    clip : bool, keyword-only
        Show the cloud's neighbourhood only (:func:`view_box`; x, y and z at one scale); points
        beyond it are left out and counted in the trace name.
    height_px : int, keyword-only
        Figure height in pixels.

    Returns
    -------
    plotly.graph_objects.Figure
    """
    pts = _points(points_mm)
    box = _box_of([pts], clip)
    fig = go.Figure(_cloud_trace(pts, _colors(colors, pts.shape[0]), name=name, marker_size=marker_size,
                                 max_points=max_points, seed=seed, box=box))
    fig.update_layout(title=title or f"{name}: {pts.shape[0]} points", scene=_scene(camera_view, box),
                      height=int(height_px), margin={"l": 10, "r": 10, "b": 10, "t": 40})
    return fig


def plot_cloud_stages(
    stages: Mapping[str, np.ndarray],
    *,
    title: str | None = None,
    max_points: int = 15000,
    marker_size: float = 1.5,
    seed: int = 0,
    camera_view: bool = True,
    clip: bool = True,
) -> go.Figure:
    """Several pipeline stages side by side, one 3-D scene each (e.g. raw, denoised, filled).

    Parameters
    ----------
    stages : mapping str -> array_like (N_i, 3), float (mm)
        Stage name to points, in display order (at most 4 per row).
    title : str, optional, keyword-only
    max_points, marker_size, seed, camera_view : keyword-only
        As :func:`plot_cloud`, per stage.
    clip : bool, keyword-only
        Show every stage in the same neighbourhood (:func:`view_box` of all stages' points), so
        that the flying pixels of a raw stage do not squash it and the stages compare at one scale.

    Returns
    -------
    plotly.graph_objects.Figure
        One Scatter3d per stage, in scenes ``scene``, ``scene2``, ...
    """
    if not stages:
        raise ValidationError("stages: expected at least one stage, got none")
    names = list(stages)
    cols = min(len(names), 4)
    rows = int(np.ceil(len(names) / cols))
    pts = {k: _points(v, f"stages[{k!r}]") for k, v in stages.items()}
    box = _box_of(list(pts.values()), clip)
    inside = [p[_inside(p, box), 2] for p in pts.values()]
    zs = np.concatenate(inside) if inside else np.zeros(0)
    crange = tuple(float(v) for v in np.percentile(zs, [1.0, 99.0])) if zs.size else None

    def subtitle(k: str) -> str:
        n_out = int((~_inside(pts[k], box)).sum())
        return f"{k} ({pts[k].shape[0]} points" + (f", {n_out} beyond the view)" if n_out else ")")

    fig = make_subplots(
        rows=rows, cols=cols, specs=[[{"type": "scene"}] * cols for _ in range(rows)],
        subplot_titles=[subtitle(k) for k in names], horizontal_spacing=0.04, vertical_spacing=0.06,
    )
    for i, k in enumerate(names):
        fig.add_trace(
            _cloud_trace(pts[k], None, name=k, marker_size=marker_size, max_points=max_points, seed=seed,
                         color=None, box=box, crange=crange),
            row=i // cols + 1, col=i % cols + 1,
        )
    layout = {}
    for i in range(len(names)):
        layout["scene" if i == 0 else f"scene{i + 1}"] = _scene(camera_view, box)
    fig.update_traces(marker={"showscale": False})
    fig.update_layout(title=title or "point cloud stages", showlegend=False,
                      height=460 * rows, margin={"l": 10, "r": 10, "b": 10, "t": 70}, **layout)
    return fig


def plot_pca_frame(
    points_mm,
    *,
    center_mm,
    axes,
    lengths_mm=None,
    title: str | None = None,
    max_points: int = 30000,
    marker_size: float = 1.5,
    seed: int = 0,
) -> go.Figure:
    """A cloud with its principal-axis frame drawn as three arrows from the centre.

    Parameters
    ----------
    points_mm : array_like, shape (N, 3), float (mm)
    center_mm : array_like, shape (3,), float (mm), keyword-only
        Origin of the frame (the centroid).
    axes : array_like, shape (3, 3), keyword-only
        Principal axes as **rows** (first = largest variance), unit vectors in the points' frame.
    lengths_mm : array_like, shape (3,), optional, keyword-only
        Arrow lengths; default 2 standard deviations of the points along each axis (at least 1 mm).
    title : str, optional, keyword-only
    max_points, marker_size, seed : keyword-only
        As :func:`plot_cloud`.

    Returns
    -------
    plotly.graph_objects.Figure
        The cloud trace, then one line trace per axis named ``axis 1`` .. ``axis 3`` (red, green, blue).
    """
    pts = _points(points_mm)
    c = np.asarray(center_mm, dtype=np.float64).reshape(-1)
    ax = np.asarray(axes, dtype=np.float64)
    if c.shape != (3,) or ax.shape != (3, 3):
        raise ValidationError(f"center_mm, axes: expected shapes (3,) and (3, 3), got {c.shape} and {ax.shape}")
    ax = ax / np.linalg.norm(ax, axis=1, keepdims=True)
    if lengths_mm is None:
        spread = (pts - c) @ ax.T if pts.shape[0] else np.zeros((1, 3))
        lengths = np.maximum(2.0 * spread.std(axis=0), 1.0)
    else:
        lengths = np.asarray(lengths_mm, dtype=np.float64).reshape(3)
    box = _box_of([pts], True)
    fig = go.Figure(_cloud_trace(pts, None, name="points", marker_size=marker_size, max_points=max_points,
                                 seed=seed, color="rgba(120,120,120,0.6)", box=box))
    for i in range(3):
        end = c + lengths[i] * ax[i]
        fig.add_trace(go.Scatter3d(
            x=[c[0], end[0]], y=[c[1], end[1]], z=[c[2], end[2]], mode="lines+markers", name=f"axis {i + 1}",
            line={"color": AXIS_COLORS[i], "width": 8}, marker={"size": [2, 5], "color": AXIS_COLORS[i]},
            hovertemplate=f"axis {i + 1}: {lengths[i]:.1f} mm<extra></extra>",
        ))
    fig.update_layout(title=title or "principal-axis frame", scene=_scene(False, box),
                      height=600, margin={"l": 10, "r": 10, "b": 10, "t": 40})
    return fig


def screenshot_cloud(
    points_mm,
    path=None,
    *,
    colors=None,
    scalars=None,
    window_size: tuple[int, int] = (800, 600),
    point_size: float = 2.0,
    camera_view: bool = True,
    background: str = "white",
) -> np.ndarray:
    """Render a (large) cloud offscreen with pyvista and return the image (optionally save a PNG).

    pyvista (VTK) is imported here only, so the rest of :mod:`sunkit.plots` loads without it.

    Parameters
    ----------
    points_mm : array_like, shape (N, 3), float (mm), N >= 1
    path : path, optional
        Write the screenshot as PNG.
    colors : array_like, shape (N, 3), optional, keyword-only
        RGB per point (uint8 or float in [0, 1]).
    scalars : array_like, shape (N,), optional, keyword-only
        Values mapped through the default colormap (ignored with ``colors``); default z (depth).
    window_size : (int, int), keyword-only
        Width, height in pixels.
    point_size : float, keyword-only
    camera_view : bool, keyword-only
        Look from the camera (along +z, y down); otherwise an isometric view.
    background : str, keyword-only

    Returns
    -------
    ndarray, shape (height, width, 3), uint8
    """
    import pyvista as pv  # lazy: VTK is heavy
    from vtkmodules.vtkCommonCore import vtkLogger

    pts = _points(points_mm)
    if pts.shape[0] == 0:
        raise ValidationError("points_mm: expected at least one point to render, got none")
    cloud = pv.PolyData(pts)
    rgb = _colors(colors, pts.shape[0])
    # without a display VTK warns "bad X server connection" on stderr, then renders offscreen anyway
    verbosity = vtkLogger.GetCurrentVerbosityCutoff()
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
    plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
    try:
        plotter.set_background(background)
        if rgb is not None:
            cloud["rgb"] = rgb
            plotter.add_mesh(cloud, scalars="rgb", rgb=True, point_size=point_size, style="points")
        else:
            vals = pts[:, 2] if scalars is None else np.asarray(scalars, dtype=np.float64).reshape(-1)
            if vals.shape[0] != pts.shape[0]:
                raise ValidationError(f"scalars: expected {pts.shape[0]} values, got {vals.shape[0]}")
            cloud["value"] = vals
            plotter.add_mesh(cloud, scalars="value", point_size=point_size, style="points",
                             show_scalar_bar=False)
        if camera_view:
            center = pts.mean(axis=0)
            dist = float(np.ptp(pts, axis=0).max()) * 2.0 + 1.0
            plotter.camera.position = tuple(center - np.array([0.0, 0.0, dist]))
            plotter.camera.focal_point = tuple(center)
            plotter.camera.up = (0.0, -1.0, 0.0)
            plotter.reset_camera()
        else:
            plotter.view_isometric()
        if path is not None:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        img = plotter.screenshot(None if path is None else str(path), return_img=True)
    finally:
        plotter.close()
        vtkLogger.SetStderrVerbosity(verbosity)
    return np.asarray(img)[..., :3].astype(np.uint8)
