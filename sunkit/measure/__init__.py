"""Measurement of sunflower heads from masks and depth: diameter, rim thickness, tilt, fusion.

Entry points: :func:`measure_view` (one capture -> :class:`ViewMeasurement`) and
:func:`fuse_plant` (a plant's views -> :class:`PlantMeasurement`); the building blocks
(:func:`measure_diameter`, :func:`measure_thickness`, :func:`disc_tilt`) work on point arrays.
Every diameter and thickness carries a standard uncertainty (``diameter_u_mm``, ``thickness_u_mm``;
the budget is :mod:`sunkit.measure.uncertainty`), and every view what it fitted, in the camera
frame (:class:`MeasuredGeometry`). All lengths are millimetres.
"""

from sunkit.measure.config import MeasureConfig, load_config, save_config
from sunkit.measure.diameter import fit_circle, fit_ellipse, hull_diameter, measure_diameter
from sunkit.measure.fragments import drop_stray_fragments
from sunkit.measure.fuse import fuse_plant
from sunkit.measure.geometry import BandSurface, Circle3D, Ellipse3D, MeasuredGeometry, Plane3D
from sunkit.measure.outline import region_boundary_px
from sunkit.measure.plain import measure_view_plain, plain_open3d_chain
from sunkit.measure.results import DiameterResult, PlantMeasurement, ThicknessResult, ViewMeasurement
from sunkit.measure.thickness import measure_thickness
from sunkit.measure.tilt import disc_tilt
from sunkit.measure.view import measure_view

__all__ = [
    "MeasureConfig",
    "load_config",
    "save_config",
    "fit_circle",
    "fit_ellipse",
    "hull_diameter",
    "measure_diameter",
    "fuse_plant",
    "measure_view_plain",
    "plain_open3d_chain",
    "DiameterResult",
    "PlantMeasurement",
    "ThicknessResult",
    "ViewMeasurement",
    "measure_thickness",
    "disc_tilt",
    "measure_view",
    "region_boundary_px",
    "drop_stray_fragments",
    "MeasuredGeometry",
    "Ellipse3D",
    "Circle3D",
    "Plane3D",
    "BandSurface",
]
