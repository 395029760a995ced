"""What a view's measurement fitted, as data: outline, ellipse, circle, head axis, band and its planes.

A :class:`MeasuredGeometry` is the geometry behind one :class:`sunkit.measure.ViewMeasurement`'s
numbers, in the camera frame (x right, y down, z forward), millimetres, so that a figure, a check
or a later method can start from the fit instead of from the masks:

- **front view**: the disc outline points used (the mask's boundary placed on the fitted disc
  surface), which of them lie on the fitted outer ellipse (the rest are occlusion dents), the
  ellipse (centre, unit normal, unit major-axis direction, full axes) and the least-squares circle;
- **side view**: the band outline points on the band surface, which of them lie on the band's
  front (disc-margin) or back boundary plane, the band surface (cone axis line, radius, taper) and
  the two planes (a point and the unit normal each: the head axis);
- **both**: the head axis (unit, out of the disc face), the shares of the outline that a nearer
  surface hides and that have no depth beside them (:func:`sunkit.measure.outline.outline_occlusion`),
  and the uncertainty budget of each number (:mod:`sunkit.measure.uncertainty`).

``to_dict`` gives plain JSON types and ``from_dict`` reads them back exactly (outline points are
stored rounded to 0.001 mm, so their JSON text is short and round-trips without loss).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from sunkit.errors import ValidationError

__all__ = ["GEOMETRY_SCHEMA", "Ellipse3D", "Circle3D", "Plane3D", "BandSurface", "MeasuredGeometry"]

GEOMETRY_SCHEMA = 1
"""Version of the :meth:`MeasuredGeometry.to_dict` layout."""

_POINT_DECIMALS = 3  # outline points are kept to 0.001 mm, far below any pixel footprint


def _vec(value: Any, name: str, n: int = 3) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (n,):
        raise ValidationError(f"{name}: expected a vector of {n} numbers, got shape {a.shape}")
    return a


def _num(value: Any) -> float:
    """A JSON number or null as float (null = NaN)."""
    return float("nan") if value is None else float(value)


def _json_num(value: float) -> float | None:
    """A float for JSON: NaN and infinities become null (JSON has neither)."""
    v = float(value)
    return v if math.isfinite(v) else None


def _json_vec(a: np.ndarray) -> list[float | None]:
    return [_json_num(v) for v in np.asarray(a, dtype=np.float64).tolist()]


def _check_keys(cls: type, d: Mapping[str, Any]) -> None:
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ValidationError(f"{cls.__name__}: unknown key(s) {unknown}; expected some of {sorted(names)}")


@dataclass(frozen=True, eq=False)
class Ellipse3D:
    """An ellipse in a plane of the camera frame (the disc outline fitted in the disc's plane).

    Attributes
    ----------
    centre_mm : (3,) float64
        Centre, mm, camera frame.
    normal : (3,) float64
        Unit normal of the ellipse's plane (towards the camera).
    major_axis : (3,) float64
        Unit direction of the major axis, in the plane.
    major_mm, minor_mm : float
        Full axes (diameters), mm; ``major_mm >= minor_mm``.
    """

    centre_mm: np.ndarray
    normal: np.ndarray
    major_axis: np.ndarray
    major_mm: float
    minor_mm: float

    def points(self, n: int = 72) -> np.ndarray:
        """(n, 3) float64 points evenly spaced in angle around the ellipse, mm, camera frame."""
        minor_axis = np.cross(self.normal, self.major_axis)
        ang = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
        return (self.centre_mm + np.outer(0.5 * self.major_mm * np.cos(ang), self.major_axis)
                + np.outer(0.5 * self.minor_mm * np.sin(ang), minor_axis))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (vectors as lists, mm)."""
        return {"centre_mm": _json_vec(self.centre_mm), "normal": _json_vec(self.normal),
                "major_axis": _json_vec(self.major_axis), "major_mm": _json_num(self.major_mm),
                "minor_mm": _json_num(self.minor_mm)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Ellipse3D:
        """The inverse of :meth:`to_dict` (raises ``ValidationError`` for a malformed mapping)."""
        _check_keys(cls, d)
        return cls(_vec(d["centre_mm"], "centre_mm"), _vec(d["normal"], "normal"),
                   _vec(d["major_axis"], "major_axis"), _num(d["major_mm"]), _num(d["minor_mm"]))


@dataclass(frozen=True, eq=False)
class Circle3D:
    """A circle in a plane of the camera frame.

    Attributes
    ----------
    centre_mm : (3,) float64
        Centre, mm, camera frame.
    normal : (3,) float64
        Unit normal of its plane.
    diameter_mm : float
    """

    centre_mm: np.ndarray
    normal: np.ndarray
    diameter_mm: float

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (vectors as lists, mm)."""
        return {"centre_mm": _json_vec(self.centre_mm), "normal": _json_vec(self.normal),
                "diameter_mm": _json_num(self.diameter_mm)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Circle3D:
        """The inverse of :meth:`to_dict`."""
        _check_keys(cls, d)
        return cls(_vec(d["centre_mm"], "centre_mm"), _vec(d["normal"], "normal"), _num(d["diameter_mm"]))


@dataclass(frozen=True, eq=False)
class Plane3D:
    """A plane of the camera frame: ``{x : (x - point_mm) . normal = 0}``.

    Attributes
    ----------
    point_mm : (3,) float64
        A point of the plane, mm (for a band plane: on the head axis).
    normal : (3,) float64
        Unit normal (for a band plane: the head axis, out of the disc face).
    """

    point_mm: np.ndarray
    normal: np.ndarray

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) float64 signed distance (mm) of (N, 3) points from the plane, positive along ``normal``."""
        return (np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.point_mm) @ self.normal

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (vectors as lists, mm)."""
        return {"point_mm": _json_vec(self.point_mm), "normal": _json_vec(self.normal)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Plane3D:
        """The inverse of :meth:`to_dict`."""
        _check_keys(cls, d)
        return cls(_vec(d["point_mm"], "point_mm"), _vec(d["normal"], "normal"))


@dataclass(frozen=True, eq=False)
class BandSurface:
    """The rim band's surface: a cone (a cylinder when ``slope`` is 0) around the head axis.

    Attributes
    ----------
    point_mm : (3,) float64
        A point on the axis line, mm, camera frame.
    axis : (3,) float64
        Unit axis direction (out of the disc face when known).
    radius_mm : float
        Radius at ``point_mm``.
    slope : float
        Radius change per mm along ``axis`` (dimensionless).
    scale_mm : float
        Robust scale of the band points' radial residuals, mm (the depth noise seen on the band).
    """

    point_mm: np.ndarray
    axis: np.ndarray
    radius_mm: float
    slope: float
    scale_mm: float

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (vectors as lists, mm)."""
        return {"point_mm": _json_vec(self.point_mm), "axis": _json_vec(self.axis),
                "radius_mm": _json_num(self.radius_mm), "slope": _json_num(self.slope),
                "scale_mm": _json_num(self.scale_mm)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> BandSurface:
        """The inverse of :meth:`to_dict`."""
        _check_keys(cls, d)
        return cls(_vec(d["point_mm"], "point_mm"), _vec(d["axis"], "axis"), _num(d["radius_mm"]),
                   _num(d["slope"]), _num(d["scale_mm"]))


_PARTS = {"ellipse": Ellipse3D, "circle": Circle3D, "band": BandSurface, "front_plane": Plane3D,
          "back_plane": Plane3D}


@dataclass(frozen=True, eq=False)
class MeasuredGeometry:
    """The geometry one view's measurement fitted (see the module docstring), mm, camera frame.

    Attributes
    ----------
    view : str
        ``front`` or ``side``.
    outline_mm : (K, 3) float64
        The outline points used: front, the disc-surface boundary on the fitted disc surface; side,
        the band boundary on the band surface. Rounded to 0.001 mm.
    on_model : (K,) bool
        Front: the point lies on the fitted outer ellipse (the rest are occlusion dents or strays);
        side: it lies on the band's front or back boundary plane (the rest outline petals, bracts
        or the silhouette).
    head_axis : (3,) float64 or None
        Unit head axis (disc normal), out of the disc face; None when no axis was found.
    ellipse, circle : Ellipse3D, Circle3D or None
        Front view: the ellipse fitted to the outer outline and the least-squares circle.
    band : BandSurface or None
        Side view: the band surface.
    front_plane, back_plane : Plane3D or None
        Side view: the band's boundary plane at the disc margin and at the back of the head;
        the rim thickness is their distance (or, when that is smaller, the outline's axial span
        plus two pixels: the planes are envelopes and never wider than the outline).
    outline_hidden_fraction, outline_unknown_fraction : float
        Shares of the outline (in [0, 1]) with a nearer surface just outside it, and with no depth
        beside it; NaN when not tested.
    budgets : dict of str to dict of str to float
        Per trait (``diameter``, ``thickness``): the uncertainty budget's terms (mm) and their
        quadrature sum ``u_mm`` (:mod:`sunkit.measure.uncertainty`).
    """

    view: str
    outline_mm: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    on_model: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    head_axis: np.ndarray | None = None
    ellipse: Ellipse3D | None = None
    circle: Circle3D | None = None
    band: BandSurface | None = None
    front_plane: Plane3D | None = None
    back_plane: Plane3D | None = None
    outline_hidden_fraction: float = float("nan")
    outline_unknown_fraction: float = float("nan")
    budgets: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        pts = np.round(np.asarray(self.outline_mm, dtype=np.float64).reshape(-1, 3), _POINT_DECIMALS) + 0.0
        on = np.asarray(self.on_model, dtype=bool).reshape(-1)
        if len(on) != len(pts):
            raise ValidationError(f"MeasuredGeometry: on_model has {len(on)} entries for {len(pts)} outline points")
        object.__setattr__(self, "outline_mm", pts)
        object.__setattr__(self, "on_model", on)
        if self.head_axis is not None:
            object.__setattr__(self, "head_axis", _vec(self.head_axis, "head_axis"))

    @property
    def on_model_fraction(self) -> float:
        """Share of the outline on the fitted model (the visible, unoccluded part), in [0, 1]; NaN without points."""
        return float(self.on_model.mean()) if len(self.on_model) else float("nan")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types: ``schema``, the attributes (vectors and points as lists, mm; None for a
        missing part) and ``on_model_fraction`` (derived from ``on_model``)."""
        d: dict[str, Any] = {"schema": GEOMETRY_SCHEMA, "view": self.view,
                             "head_axis": None if self.head_axis is None else _json_vec(self.head_axis)}
        for name in _PARTS:
            part = getattr(self, name)
            d[name] = None if part is None else part.to_dict()
        d["on_model_fraction"] = _json_num(self.on_model_fraction)  # derived: the visible share
        d["outline_hidden_fraction"] = _json_num(self.outline_hidden_fraction)
        d["outline_unknown_fraction"] = _json_num(self.outline_unknown_fraction)
        d["budgets"] = {t: {k: _json_num(v) for k, v in terms.items()} for t, terms in self.budgets.items()}
        d["outline_mm"] = self.outline_mm.tolist()
        d["on_model"] = [bool(v) for v in self.on_model]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MeasuredGeometry:
        """Rebuild from :meth:`to_dict` output (e.g. read back from JSON).

        Parameters
        ----------
        d : mapping
            :meth:`to_dict` output; ``schema`` must be :data:`GEOMETRY_SCHEMA`.

        Returns
        -------
        MeasuredGeometry
            Equal, field by field, to the one that was written.

        Raises
        ------
        ValidationError
            Another schema, an unknown key or a malformed vector.
        """
        if d.get("schema") != GEOMETRY_SCHEMA:
            raise ValidationError(f"MeasuredGeometry: schema {d.get('schema')!r}, expected {GEOMETRY_SCHEMA}")
        body = {k: v for k, v in d.items() if k not in ("schema", "on_model_fraction")}
        _check_keys(cls, body)
        kw: dict[str, Any] = {"view": str(body["view"])}
        for name, part in _PARTS.items():
            if body.get(name) is not None:
                kw[name] = part.from_dict(body[name])
        if body.get("head_axis") is not None:
            kw["head_axis"] = _vec(body["head_axis"], "head_axis")
        pts = body.get("outline_mm") or []
        kw["outline_mm"] = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        kw["on_model"] = np.asarray(body.get("on_model") or [], dtype=bool)
        for name in ("outline_hidden_fraction", "outline_unknown_fraction"):
            kw[name] = _num(body.get(name))
        kw["budgets"] = {str(t): {str(k): _num(v) for k, v in terms.items()}
                         for t, terms in (body.get("budgets") or {}).items()}
        return cls(**kw)
