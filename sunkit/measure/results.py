"""Result containers of the measurement functions (frozen dataclasses with ``to_dict()``)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from sunkit.errors import ValidationError
from sunkit.measure.geometry import Circle3D, Ellipse3D, MeasuredGeometry

__all__ = ["DiameterResult", "ThicknessResult", "ViewMeasurement", "PlantMeasurement"]

NAN = float("nan")


@dataclass(frozen=True)
class DiameterResult:
    """Diameter estimates of one disc boundary, mm.

    Attributes
    ----------
    diameter_mm : float
        The estimate chosen by ``method``.
    hull_diameter_mm : float
        Maximum distance between two boundary points (convex hull).
    circle_diameter_mm : float
        Diameter of the least-squares circle.
    ellipse_major_mm, ellipse_minor_mm : float
        Full axes of the ellipse fitted to the outer boundary.
    ellipse_angle_deg : float
        Direction of the major axis in the principal plane (degrees from its first axis).
    outer_fraction : float
        Fraction of boundary points on the outer envelope (the rest are occlusion dents).
    n_boundary : int
        Boundary points used.
    method : str
        ``ellipse``, ``hull`` or ``circle``.
    fit_rms_mm : float
        RMS radial residual of the outer-outline points about the fitted ellipse, mm.
    n_fit : int
        Outline points on the fitted outer ellipse.
    hull_guard : bool
        The ellipse's major axis disagreed with the outline's hull and the hull replaced it.
    circle_fallback : bool
        Too little of the outline was visible for the ellipse's major axis: the circle fitted to
        the visible arc gave ``diameter_mm`` (``ellipse`` method only).
    visible_fraction : float
        Share of the boundary points that entered the fits (the rest were hidden by a nearer
        surface), in [0, 1].
    visible_arc : float
        Share of the directions around the fitted ellipse's centre (5 degree sectors) that the
        fitted points cover, in [0, 1]: about 1 minus the share of the disc's outline hidden.
    ellipse, circle : Ellipse3D, Circle3D or None
        The fitted ellipse and circle in the camera frame (not in ``to_dict``).
    on_ellipse : (n_boundary,) bool or None
        Which boundary points lie on the fitted outer ellipse (not in ``to_dict``).
    """

    diameter_mm: float
    hull_diameter_mm: float
    circle_diameter_mm: float
    ellipse_major_mm: float
    ellipse_minor_mm: float
    ellipse_angle_deg: float
    outer_fraction: float
    n_boundary: int
    method: str
    fit_rms_mm: float = NAN
    n_fit: int = 0
    hull_guard: bool = False
    circle_fallback: bool = False
    visible_fraction: float = 1.0
    visible_arc: float = 1.0
    ellipse: Ellipse3D | None = field(default=None, repr=False, compare=False)
    circle: Circle3D | None = field(default=None, repr=False, compare=False)
    on_ellipse: np.ndarray | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The scalar estimates as a dict (without ``ellipse``, ``circle``, ``on_ellipse``)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("ellipse", "circle", "on_ellipse")}


@dataclass(frozen=True)
class ThicknessResult:
    """Rim-thickness estimate of one band, mm.

    Attributes
    ----------
    thickness_mm : float
        The estimate chosen by ``method``.
    extent_mm : float
        1-99 % extent of the boundary (or band) points along the axis (the plain estimate).
    sector_median_mm : float
        Median of the per-sector thicknesses (a lower bound under occlusion).
    n_sectors : int
        Sectors with both boundary curves measured.
    method : str
        ``planes``, ``sectors``, ``curves`` or ``extent``.
    n_upper, n_lower : int
        ``planes`` only: outline points on the front (disc-margin) and the back boundary plane;
        -1 for the other methods. Few points on one plane mean that boundary is hidden.
    upper_mm, lower_mm : float
        ``planes`` only: offsets of the front and back plane along the band's axis from its axis
        point, mm (NaN for the other methods).
    rms_upper_mm, rms_lower_mm : float
        ``planes`` only: RMS axial residual of the outline points on each plane, mm.
    """

    thickness_mm: float
    extent_mm: float
    sector_median_mm: float
    n_sectors: int
    method: str
    n_upper: int = -1
    n_lower: int = -1
    upper_mm: float = NAN
    lower_mm: float = NAN
    rms_upper_mm: float = NAN
    rms_lower_mm: float = NAN

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict."""
        return asdict(self)


@dataclass(frozen=True)
class ViewMeasurement:
    """The measurement of one capture (one table row of ``views.csv``).

    Attributes
    ----------
    plant_id, view : str
        Identity (``view`` is ``front`` or ``side``).
    diameter_mm : float
        Disc diameter (front: the disc-surface boundary; side: the band's lateral extent); NaN when
        the view cannot give it.
    thickness_mm : float
        Rim thickness (side views only; NaN for front views).
    diameter_u_mm, thickness_u_mm : float
        Standard uncertainty of ``diameter_mm`` and ``thickness_mm``, mm: the quadrature sum of
        the view's uncertainty budget (:mod:`sunkit.measure.uncertainty`; its terms are in
        ``geometry.budgets``); NaN where the number is.
    n_points : int
        Interior depth points used (after denoising).
    status : str
        ``ok`` or ``failed``.
    error : str
        Why the view failed (empty when ok).
    flags : str
        ``;``-joined quality flags (``too_few_points``, ``low_depth_fill``, ``mask_touches_border``,
        ``implausible_diameter``, ``implausible_thickness``, ``no_edge_visible``,
        ``axis_from_band``, ``disc_axis_sparse``, ``band_axis_inconsistent``, ``band_radius_from_silhouette``,
        ``thickness_withheld_few_band_points``, ``thickness_withheld_boundary_hidden``,
        ``outline_occluded``, ``outline_circle_fit``, ``mask_depth_split``, ...; the full list with
        their meaning: ``sunkit.report.FLAG_TEXT``); empty when none.
    tilt_camera_deg : float
        Angle between the head axis (disc normal) and the camera's optical axis.
    tilt_horizontal_deg : float
        Elevation of the head axis above the horizontal, assuming an upright camera (image rows
        horizontal; positive = the disc faces upwards).
    axis_source : str
        ``disc``, ``band``, ``pca`` or empty.
    hull_diameter_mm, circle_diameter_mm, ellipse_major_mm, ellipse_minor_mm : float
        Front-view diameter estimates beside the chosen one.
    radius_mm : float
        Side view: fitted band radius.
    fill_fraction : float
        Fraction of mask pixels with valid depth.
    outline_hidden_fraction : float
        Share of the measured outline that a nearer surface hides
        (:func:`sunkit.measure.outline.outline_occlusion_points`; front: the disc outline, left out
        of the ellipse fit; side: the band outline, reported only: the band's envelope planes are
        fitted to every outline point), in [0, 1]; NaN when not evaluated.
    outline_visible_arc : float
        Front view: the share of the directions around the fitted disc centre (5 degree sectors)
        that the fitted, visible outline covers, in [0, 1] (about 1 minus the share of the disc's
        outline hidden); NaN when not evaluated.
    mask_split_fraction : float
        Share of the measured mask removed as lying at another depth than the head (a touching
        neighbour's head, :func:`sunkit.measure.occlusion.depth_split`; flag ``mask_depth_split``),
        in [0, 1]; 0 when nothing was removed, NaN when not evaluated.
    n_heads : int
        Model masks: heads the predictor's first pass saw (disc-surface or disc-edge detections above its
        ``conf``, one per head: :func:`sunkit.seg.target.distinct_heads`); -1 when not counted
        (label masks). With several, the
        target is chosen by ``PredictConfig.target``; flag ``target_ambiguous`` when two heads were
        about as likely.
    method : str
        Short description of the chain (boundary / diameter / thickness methods).
    params : dict
        The resolved MeasureConfig (not in ``to_dict``).
    geometry : MeasuredGeometry or None
        What was fitted, in the camera frame (not in ``to_dict``: it is no table column; see
        :meth:`to_json`); None for a failed view.
    """

    plant_id: str
    view: str
    diameter_mm: float = NAN
    thickness_mm: float = NAN
    diameter_u_mm: float = NAN
    thickness_u_mm: float = NAN
    n_points: int = 0
    status: str = "ok"
    error: str = ""
    flags: str = ""
    tilt_camera_deg: float = NAN
    tilt_horizontal_deg: float = NAN
    axis_source: str = ""
    hull_diameter_mm: float = NAN
    circle_diameter_mm: float = NAN
    ellipse_major_mm: float = NAN
    ellipse_minor_mm: float = NAN
    radius_mm: float = NAN
    fill_fraction: float = NAN
    outline_hidden_fraction: float = NAN
    outline_visible_arc: float = NAN
    mask_split_fraction: float = NAN
    n_heads: int = -1
    method: str = ""
    params: dict = field(default_factory=dict, repr=False, compare=False)
    geometry: MeasuredGeometry | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        """True when the view measured (``status == "ok"``)."""
        return self.status == "ok"

    def to_dict(self) -> dict[str, Any]:
        """One ``views.csv`` row (without ``params`` and ``geometry``)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("params", "geometry")}

    def to_json(self) -> dict[str, Any]:
        """The row and the geometry: :meth:`to_dict` plus ``geometry`` (:meth:`MeasuredGeometry.to_dict`
        or None), read back by :meth:`from_dict`."""
        d = self.to_dict()
        d["geometry"] = None if self.geometry is None else self.geometry.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ViewMeasurement:
        """Rebuild a measurement from :meth:`to_dict` or :meth:`to_json` output (``from_dict(v.to_dict()) == v``).

        Parameters
        ----------
        d : mapping
            A ``views.csv`` row as a dict, e.g. read back from JSON: keys are field names other
            than ``params`` (``plant_id`` and ``view`` required, the others optional); a ``None``
            value (JSON ``null``, as in a failed row) takes the field's default (NaN for the
            lengths in mm and angles in degrees, ``""`` for text, 0 for ``n_points``). A
            ``geometry`` mapping (as :meth:`to_json` writes it) becomes a
            :class:`~sunkit.measure.geometry.MeasuredGeometry`.

        Returns
        -------
        ViewMeasurement
            With empty ``params`` (``to_dict`` does not carry them).

        Raises
        ------
        ValidationError
            A key is not a field of ``ViewMeasurement`` (or is ``params``), or the geometry is malformed.
        """
        names = {f.name for f in fields(cls) if f.name != "params"}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValidationError(f"ViewMeasurement: unknown key(s) {unknown}; expected some of {sorted(names)}")
        kw = {k: v for k, v in d.items() if v is not None}
        if isinstance(kw.get("geometry"), Mapping):
            kw["geometry"] = MeasuredGeometry.from_dict(kw["geometry"])
        return cls(**kw)


@dataclass(frozen=True)
class PlantMeasurement:
    """The fused measurement of one plant (one table row of ``plants.csv``).

    Attributes
    ----------
    plant_id : str
    diameter_mm : float
        Fused diameter (``fuse``: the front view's, the mean or the max of the available view diameters).
    thickness_mm : float
        Rim thickness (from the side view(s)).
    diameter_front_mm, diameter_side_mm : float
        Per-view diameters (NaN when missing or failed).
    diameter_u_mm, thickness_u_mm : float
        Standard uncertainty of ``diameter_mm`` and ``thickness_mm``, mm: the views' uncertainties
        combined as the fusion combines the values, with the views' disagreement and the spread of
        several frames in quadrature (:func:`sunkit.measure.uncertainty.fused_uncertainty`).
    view_diff_mm : float
        Side minus front diameter.
    view_diff_pct : float
        ``view_diff_mm`` in percent of the front diameter.
    n_views : int
        Views that measured successfully.
    fuse : str
        ``front``, ``mean`` or ``max``.
    flags : str
        Union of the views' flags, prefixed by view (``front:low_depth_fill``), then the fusion's
        own (``front_outline_occluded``, ``views_disagree``).
    diameter_source : str
        Where ``diameter_mm`` came from: ``front``, ``side``, ``mean`` or ``none``.
    diameter_reason : str
        Why (:func:`sunkit.measure.fuse_plant`): ``fuse_front``, ``fuse_mean``, ``fuse_max`` (the
        rule), ``only_front``, ``only_side``, ``no_view``, ``side_larger`` (with
        ``disagree_rule="larger"``: the front outline is taken as hidden), ``front_outline_hidden``
        (the front outline's visible arc is too short) or ``views_disagree`` (two views that
        disagree: the value ``disagree_rule`` takes).
    """

    plant_id: str
    diameter_mm: float = NAN
    thickness_mm: float = NAN
    diameter_front_mm: float = NAN
    diameter_side_mm: float = NAN
    diameter_u_mm: float = NAN
    thickness_u_mm: float = NAN
    view_diff_mm: float = NAN
    view_diff_pct: float = NAN
    n_views: int = 0
    fuse: str = "mean"
    flags: str = ""
    diameter_source: str = ""
    diameter_reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """One ``plants.csv`` row."""
        return asdict(self)


def isnan(x: float) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))
