"""See what was measured, in 3-D (pyvista / VTK): the scene of :func:`sunkit.plots.plot_measurement`.

:func:`plot_measurement_pyvista` draws the same :class:`~sunkit.plots.measurement_scene.MeasurementScene`
(cloud around the head, outline points, fitted curves, band planes as translucent discs, head
axis, diameter chord, thickness; mm, camera frame x right, y down, z forward) into a
``pyvista.Plotter``. In JupyterLab, ``plotter.show()`` is interactive with the trame backend when
trame is installed and a static image otherwise; without a display (``pyvista.OFF_SCREEN`` set, or
no ``DISPLAY`` on Linux) the plotter renders offscreen, and ``screenshot=`` writes a PNG. pyvista
is imported when the function is called, never with :mod:`sunkit.plots`.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import numpy as np

from sunkit.plots.measurement_scene import measurement_scene
from sunkit.plots.overlays import MASK_COLORS, OFF_MODEL_COLOR, ON_MODEL_COLOR

__all__ = ["jupyter_backend", "plot_measurement_pyvista"]

_COLORS = {  # as the plotly figure
    "ellipse": "#00b0ff", "circle": "#bebebe", "band front plane": "#00b0ff", "band back plane": "#ff4081",
    "head axis": "#d50000", "diameter chord": "#2962ff", "thickness": "#ffd600",
}
_TINT = 0.45


def jupyter_backend() -> str:
    """The pyvista notebook backend to use: ``"trame"`` (interactive) when trame and its VTK and
    Vuetify widgets are installed, else ``"static"`` (an image).

    Returns
    -------
    str
    """
    needed = ("trame", "trame_vtk", "trame_vuetify")
    return "trame" if all(importlib.util.find_spec(m) is not None for m in needed) else "static"


def _headless() -> bool:
    import pyvista as pv

    if pv.OFF_SCREEN:
        return True
    return sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY")


def _in_notebook() -> bool:
    shell = sys.modules.get("IPython")
    ip = shell.get_ipython() if shell is not None and hasattr(shell, "get_ipython") else None
    return ip is not None and type(ip).__name__ == "ZMQInteractiveShell"


def plot_measurement_pyvista(
    capture,
    masks,
    measurement,
    *,
    screenshot: str | os.PathLike[str] | None = None,
    window_size: tuple[int, int] = (900, 650),
    max_points: int = 200000,
    half_size_mm: float | None = None,
    point_size: float = 3.0,
    seed: int = 0,
):
    """One view's measurement as a pyvista scene: the cloud and everything the view fitted.

    Parameters
    ----------
    capture : sunkit.io.Capture or None
        The capture measured; None draws the geometry alone.
    masks : array_like, shape (C, H, W), bool, or None
        Its class masks (class 0 ``disc_surface`` tinted cyan, 1 ``disc_edge`` magenta).
    measurement : ViewMeasurement, MeasuredGeometry or path
        As :func:`sunkit.plots.plot_measurement`.
    screenshot : path, optional, keyword-only
        Render offscreen, write this PNG, close the plotter and return the path.
    window_size : (int, int), keyword-only
        Width, height in pixels.
    max_points : int, keyword-only
        Most cloud points (VTK draws far more than a browser).
    half_size_mm : float, optional, keyword-only
        As :func:`sunkit.plots.plot_measurement`.
    point_size : float, keyword-only
        Cloud point size in pixels.
    seed : int, keyword-only

    Returns
    -------
    pyvista.Plotter or pathlib.Path
        The plotter, not yet shown (call ``.show()``: in a notebook with :func:`jupyter_backend`'s
        backend, offscreen when headless), or ``screenshot`` once written.
    """
    import pyvista as pv  # lazy: VTK is heavy
    from vtkmodules.vtkCommonCore import vtkLogger

    scene = measurement_scene(capture, masks, measurement, max_points=max_points, half_size_mm=half_size_mm,
                              seed=seed)
    notebook = screenshot is None and _in_notebook()
    off_screen = screenshot is not None or (not notebook and _headless())
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)  # no "bad X server connection" noise
    theme = pv.themes.DocumentTheme()
    theme.jupyter_backend = jupyter_backend() if notebook else None
    pl = pv.Plotter(off_screen=off_screen, notebook=notebook, window_size=list(window_size), theme=theme)
    pl.set_background("white")
    cloud = scene.cloud
    if cloud is not None and len(cloud):
        rgb = cloud.colors.astype(np.float64)
        for k in (0, 1):
            sel = cloud.classes == k
            rgb[sel] = (1 - _TINT) * rgb[sel] + _TINT * np.asarray(MASK_COLORS[k], float)
        poly = pv.PolyData(cloud.points_mm)
        poly["rgb"] = np.round(rgb).astype(np.uint8)
        pl.add_mesh(poly, scalars="rgb", rgb=True, point_size=point_size, style="points")
    for pts, color, name in ((scene.outline_on_mm, ON_MODEL_COLOR, "outline (on model)"),
                             (scene.outline_off_mm, OFF_MODEL_COLOR, "outline (off model)")):
        if len(pts):
            pl.add_mesh(pv.PolyData(pts), color=tuple(c / 255 for c in color), point_size=point_size + 4,
                        render_points_as_spheres=True, label=name)
    for name, pts in scene.curves.items():
        pl.add_mesh(pv.lines_from_points(np.vstack([pts, pts[:1]])), color=_COLORS[name], line_width=5, label=name)
        if name in scene.discs:
            centre, normal, r = scene.discs[name]
            pl.add_mesh(pv.Disc(center=centre, normal=normal, inner=0.0, outer=r, c_res=72), color=_COLORS[name],
                        opacity=0.25)
    for name, (a, b) in scene.segments.items():
        if name == "head axis":
            length = float(np.linalg.norm(b - a))
            pl.add_mesh(pv.Arrow(start=a, direction=b - a, scale=length, tip_length=0.2, tip_radius=0.06,
                                 shaft_radius=0.02), color=_COLORS[name], label=name)
        else:
            pl.add_mesh(pv.Line(a, b), color=_COLORS[name], line_width=6, label=name)
    pl.add_legend(bcolor="white", face="line", size=(0.2, 0.22), loc="upper left")
    pl.add_text(scene.title, position="upper_edge", font_size=10, color="black")
    lo, hi = scene.ranges_mm[:, 0], scene.ranges_mm[:, 1]
    pl.show_bounds(bounds=[lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]], xtitle="x (mm)", ytitle="y (mm)",
                   ztitle="z (mm)", color="black", font_size=10, location="outer")
    c = scene.centre_mm
    eye = np.array([0.45, -0.4, -0.8])  # behind and up-right of the camera, as the plotly figure
    pl.camera_position = [tuple(c + 3.0 * scene.half_size_mm * eye / np.linalg.norm(eye)), tuple(c), (0.0, -1.0, 0.0)]
    pl.reset_camera()  # the same direction, at the distance that shows the whole cube
    pl.camera.zoom(0.9)  # room for the tick labels
    if screenshot is None:
        return pl
    path = Path(screenshot)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        pl.screenshot(str(path))
    finally:
        pl.close()
    return path
