"""What a 3-D figure of one view's measurement draws, as arrays: the scene both renderers share.

:func:`measurement_scene` turns a capture, its masks and the view's measurement (a
:class:`~sunkit.measure.ViewMeasurement`, its :class:`~sunkit.measure.geometry.MeasuredGeometry`
or an ``OUT/geometry/<row>.json`` file) into a :class:`MeasurementScene`: the capture's cloud
clipped to the head's neighbourhood and decimated, the outline points, the fitted curves
(ellipse, circle, the band's boundary circles) and segments (head axis, diameter chord,
thickness), all ``float64`` millimetres in the camera frame (x right, y down, z forward).
:func:`sunkit.plots.plot_measurement` (plotly) and :func:`sunkit.plots.plot_measurement_pyvista`
draw it. numpy only.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from sunkit.cloud.export import BACKGROUND, CaptureCloud, capture_cloud
from sunkit.errors import ValidationError
from sunkit.measure.geometry import MeasuredGeometry
from sunkit.measure.results import ViewMeasurement
from sunkit.plots.overlays import _band_rings, _ring

__all__ = ["MeasurementScene", "measurement_scene"]

_MIN_HALF_SIZE_MM = 60.0


@dataclass(frozen=True, eq=False)
class MeasurementScene:
    """One view's measurement as drawable arrays (mm, camera frame).

    Attributes
    ----------
    view : str
        ``front``, ``side`` or ``""`` when unknown.
    title : str
        Plant, view and the measured numbers with their uncertainty, e.g.
        ``"p0001 front: diameter 213.4 ± 0.5 mm"``.
    flags : tuple of str
        The view's quality flags.
    centre_mm : (3,) float64
        Centre of the head's neighbourhood (the ellipse's centre, or the middle of the band).
    half_size_mm : float
        Half the side of the cube around ``centre_mm`` that the figure shows.
    cloud : CaptureCloud or None
        The capture's points inside that cube, decimated (mask points kept first); None without
        a capture.
    n_cloud_inside, n_cloud_outside : int
        Points of the capture inside the cube (before decimation) and left out beyond it.
    outline_on_mm, outline_off_mm : (K, 3) float64
        Outline points on the fitted model and off it.
    curves : dict of str to (M, 3) float64
        Closed curves by name: ``ellipse``, ``circle`` (front), ``band front plane``, ``band back
        plane`` (side: the band's boundary circles in its two planes).
    segments : dict of str to (2, 3) float64
        ``head axis`` (from the disc centre, out of the disc face), ``diameter chord`` (its length
        the view's diameter; front: along the ellipse's major axis, moved out along the head axis
        to the top of the domed disc so that its points do not hide it; side: across the line of
        sight in the front plane) and ``thickness`` (side: between the two planes, just outside
        the band on the side facing the camera).
    discs : dict of str to (centre (3,), normal (3,), radius_mm)
        The band planes as discs (side views), keyed like ``curves``.
    values_mm : dict of str to float
        ``diameter`` and ``thickness`` as measured (NaN when the view has none).
    """

    view: str
    title: str
    flags: tuple[str, ...]
    centre_mm: np.ndarray
    half_size_mm: float
    cloud: CaptureCloud | None
    n_cloud_inside: int = 0
    n_cloud_outside: int = 0
    outline_on_mm: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    outline_off_mm: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    curves: dict = field(default_factory=dict)
    segments: dict = field(default_factory=dict)
    discs: dict = field(default_factory=dict)
    values_mm: dict = field(default_factory=dict)

    @property
    def ranges_mm(self) -> np.ndarray:
        """(3, 2) float64: ``[low, high]`` per axis x, y, z of the cube shown, mm."""
        return np.column_stack([self.centre_mm - self.half_size_mm, self.centre_mm + self.half_size_mm])


def _resolve(measurement) -> tuple[ViewMeasurement | None, MeasuredGeometry | None]:
    if isinstance(measurement, str | os.PathLike):
        from sunkit.batch.capture import read_view_geometry  # the geometry file's reader

        measurement = read_view_geometry(measurement)
    if isinstance(measurement, ViewMeasurement):
        return measurement, measurement.geometry
    if isinstance(measurement, MeasuredGeometry):
        return None, measurement
    raise ValidationError("measurement: expected a ViewMeasurement, a MeasuredGeometry or the path of a geometry "
                          f"JSON file, got {type(measurement).__name__}")


def _finite(x) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else None


def _values(record: ViewMeasurement | None, geometry: MeasuredGeometry | None) -> dict[str, float]:
    d = _finite(record.diameter_mm) if record is not None else math.nan
    t = _finite(record.thickness_mm) if record is not None else math.nan
    if geometry is not None and record is None:
        if geometry.ellipse is not None:
            d = _finite(geometry.ellipse.major_mm)
        elif geometry.band is not None:
            d = 2.0 * _finite(geometry.band.radius_mm)
        if geometry.front_plane is not None and geometry.back_plane is not None:
            t = abs(float(geometry.front_plane.signed_distance(geometry.back_plane.point_mm)[0]))
    return {"diameter": d, "thickness": t}


def _title(record: ViewMeasurement | None, view: str, values: dict[str, float]) -> str:
    who = " ".join(x for x in ((record.plant_id if record is not None else ""), view) if x) or "measurement"
    parts = []
    for trait in ("diameter", "thickness"):
        v = values[trait]
        if math.isfinite(v):
            u = _finite(getattr(record, f"{trait}_u_mm", math.nan)) if record is not None else math.nan
            parts.append(f"{trait} {v:.1f} ± {u:.1f} mm" if math.isfinite(u) else f"{trait} {v:.1f} mm")
    if record is not None and record.status != "ok":
        parts.append(f"failed: {record.error}")
    return f"{who}: {', '.join(parts)}" if parts else who


def _centre(geometry: MeasuredGeometry | None, cloud: CaptureCloud | None) -> np.ndarray | None:
    if geometry is not None:
        if geometry.ellipse is not None:
            return geometry.ellipse.centre_mm.copy()
        planes = [p.point_mm for p in (geometry.front_plane, geometry.back_plane) if p is not None]
        if planes:
            return np.mean(planes, axis=0)
        if geometry.band is not None:
            return geometry.band.point_mm.copy()
        if len(geometry.outline_mm):
            return geometry.outline_mm.mean(axis=0)
    if cloud is not None and len(cloud):
        head = cloud.points_mm[cloud.classes != BACKGROUND]
        return np.median(head if len(head) else cloud.points_mm, axis=0)
    return None


def _decimate(cloud: CaptureCloud, max_points: int, rng: np.random.Generator) -> CaptureCloud:
    """At most ``max_points`` points: every mask point first (up to that budget), the rest at random."""
    if len(cloud) <= max_points:
        return cloud
    head = np.flatnonzero(cloud.classes != BACKGROUND)
    rest = np.flatnonzero(cloud.classes == BACKGROUND)
    n_head = min(len(head), max(max_points // 2, max_points - len(rest)))
    pick = [rng.choice(head, size=n_head, replace=False) if n_head < len(head) else head]
    pick.append(rng.choice(rest, size=max_points - n_head, replace=False))
    return cloud.select(np.sort(np.concatenate(pick)))


def _dome_mm(geometry: MeasuredGeometry, cloud: CaptureCloud | None, radius_mm: float) -> float:
    """How far the disc surface's points rise above the ellipse's plane (99.5th percentile plus 1 mm,
    at most 0.3 radii): the chord is drawn that far out, so that the domed disc does not hide it."""
    if cloud is None or geometry.ellipse is None:
        return 0.0
    disc = cloud.points_mm[cloud.classes == 0]
    if len(disc) == 0:
        return 0.0
    rise = (disc - geometry.ellipse.centre_mm) @ geometry.ellipse.normal
    return float(np.clip(np.percentile(rise, 99.5) + 1.0, 0.0, 0.3 * radius_mm))


def _segments(geometry: MeasuredGeometry, centre: np.ndarray, values: dict[str, float],
              radius_mm: float, dome_mm: float) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    d = values["diameter"]
    if geometry.ellipse is not None:
        origin = geometry.ellipse.centre_mm + dome_mm * geometry.ellipse.normal
        across = _unit(geometry.ellipse.major_axis)
    else:
        origin = geometry.front_plane.point_mm if geometry.front_plane is not None else centre
        axis = geometry.band.axis if geometry.band is not None else geometry.head_axis
        across = _unit(np.cross(axis, origin)) if axis is not None else None  # across the line of sight
    if across is not None and math.isfinite(d):
        out["diameter chord"] = np.stack([origin - 0.5 * d * across, origin + 0.5 * d * across])
    if geometry.head_axis is not None:
        out["head axis"] = np.stack([origin, origin + max(0.6 * radius_mm, 20.0) * geometry.head_axis])
    rings = {which: (plane, ring) for which, plane, ring in _band_rings(geometry)}
    band = geometry.band
    if len(rings) == 2 and band is not None:
        toward = _unit(-origin - (-origin @ band.axis) * band.axis)  # the band's side facing the camera
        if toward is not None:
            # just outside the band surface, so that its points do not hide the segment
            ends = [plane.point_mm + (1.04 * float(np.linalg.norm(ring[0] - plane.point_mm)) + 2.0) * toward
                    for plane, ring in (rings["front"], rings["back"])]
            out["thickness"] = np.stack(ends)
    return out


def measurement_scene(
    capture,
    masks,
    measurement,
    *,
    max_points: int = 20000,
    half_size_mm: float | None = None,
    flying_mm: float | None = 20.0,
    seed: int = 0,
) -> MeasurementScene:
    """The drawable scene of one view's measurement (see :class:`MeasurementScene`).

    Parameters
    ----------
    capture : sunkit.io.Capture or None
        The capture measured (colour ``(H, W, 3) uint8``, depth ``(H, W) uint16``); None draws the
        geometry alone.
    masks : array_like, shape (C, H, W), bool, or None
        Its class masks (class 0 ``disc_surface``, 1 ``disc_edge``): their points are kept first
        when decimating and drawn in the class colours.
    measurement : ViewMeasurement, MeasuredGeometry or path
        The view's measurement, its geometry, or its ``OUT/geometry/<row>.json`` file
        (:func:`sunkit.batch.capture.read_view_geometry`).
    max_points : int, keyword-only
        Most cloud points kept (seeded random decimation).
    half_size_mm : float, optional, keyword-only
        Half the side of the cube shown around the head; default 1.5 head radii plus 20 mm (at
        least 60 mm, and enough for every outline point). Points beyond it (the background, flying
        pixels metres away) are left out.
    flying_mm : float or None, keyword-only
        As :func:`sunkit.cloud.export.capture_cloud`.
    seed : int, keyword-only
        Seed of the decimation.

    Returns
    -------
    MeasurementScene

    Raises
    ------
    ValidationError
        ``measurement`` is of another type, ``max_points < 1``, or there is nothing to centre the
        view on (no geometry and no capture).
    """
    if max_points < 1:
        raise ValidationError(f"max_points: expected >= 1, got {max_points}")
    record, geometry = _resolve(measurement)
    view = (geometry.view if geometry is not None else record.view if record is not None else "") or ""
    values = _values(record, geometry)
    full = capture_cloud(capture, masks, flying_mm=flying_mm) if capture is not None else None
    centre = _centre(geometry, full)
    if centre is None:
        raise ValidationError("measurement_scene: no geometry and no capture: nothing to draw")
    d = values["diameter"]
    radius = 0.5 * d if math.isfinite(d) else math.nan
    outline = geometry.outline_mm if geometry is not None else np.zeros((0, 3))
    reach = float(np.abs(outline - centre).max()) if len(outline) else 0.0
    if not math.isfinite(radius):
        radius = reach if reach > 0 else _MIN_HALF_SIZE_MM
    half = float(half_size_mm) if half_size_mm is not None else max(1.5 * radius + 20.0, 1.1 * reach,
                                                                    _MIN_HALF_SIZE_MM)
    cloud, n_in, n_out = None, 0, 0
    if full is not None:
        inside = np.all(np.abs(full.points_mm - centre) <= half, axis=1)
        n_in, n_out = int(inside.sum()), int((~inside).sum())
        cloud = _decimate(full.select(inside), int(max_points), np.random.default_rng(seed))
    curves: dict[str, np.ndarray] = {}
    segments: dict[str, np.ndarray] = {}
    discs: dict[str, tuple] = {}
    if geometry is not None:
        if geometry.ellipse is not None:
            curves["ellipse"] = geometry.ellipse.points(180)
        if geometry.circle is not None and math.isfinite(geometry.circle.diameter_mm):
            c = geometry.circle
            curves["circle"] = _ring(c.centre_mm, c.normal, 0.5 * c.diameter_mm, 180)
        for which, plane, ring in _band_rings(geometry):
            curves[f"band {which} plane"] = ring
            discs[f"band {which} plane"] = (plane.point_mm, plane.normal, float(np.linalg.norm(ring[0] - plane.point_mm)))
        segments = _segments(geometry, centre, values, radius, _dome_mm(geometry, cloud, radius))
    flags = tuple(f for f in (record.flags.split(";") if record is not None and record.flags else []) if f)
    return MeasurementScene(
        view=view, title=_title(record, view, values), flags=flags, centre_mm=centre, half_size_mm=half,
        cloud=cloud, n_cloud_inside=n_in, n_cloud_outside=n_out,
        outline_on_mm=outline[geometry.on_model] if geometry is not None else outline,
        outline_off_mm=outline[~geometry.on_model] if geometry is not None else outline,
        curves=curves, segments=segments, discs=discs, values_mm=values,
    )
