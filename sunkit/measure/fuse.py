"""Dual-view fusion: one plant's front and side measurements into one row."""

from __future__ import annotations

import math

import numpy as np

from sunkit.errors import ValidationError
from sunkit.measure.results import PlantMeasurement, ViewMeasurement
from sunkit.measure.uncertainty import frames_uncertainty, fused_uncertainty

__all__ = ["fuse_plant"]


def _frames(views: list[ViewMeasurement], kind: str, trait: str) -> tuple[float, float]:
    """Median and standard uncertainty of one trait over the measured views of one kind (its frames)."""
    sel = [v for v in views if v.view == kind]
    return frames_uncertainty([getattr(v, f"{trait}_mm") for v in sel], [getattr(v, f"{trait}_u_mm") for v in sel])


def fuse_plant(
    views: list[ViewMeasurement], *, fuse: str = "mean", plant_id: str | None = None, occluded_gap: float = 0.15
) -> PlantMeasurement:
    """Fuse the view measurements of one plant.

    The front view gives the diameter; the side view gives the rim thickness and a second
    diameter (the band's lateral extent). Failed views are ignored. Several views of one kind (frames)
    are combined first, by their median. Each fused number carries a standard uncertainty (``diameter_u_mm``,
    ``thickness_u_mm``): the frames' mean's u with their spread, then the fusion rule's u with the
    views' disagreement, in quadrature (:func:`sunkit.measure.uncertainty.fused_uncertainty`).

    Parameters
    ----------
    views : list of ViewMeasurement
        The plant's views (any number, any order).
    fuse : {"mean", "max", "front"}, keyword-only
        ``mean`` of the front and side diameters (the paper's phenotyping rule), their ``max`` (a
        harvester's safety margin), or ``front``: the front view's diameter, the side view's only
        when the front view failed. With one view available, its diameter. A side view sees one
        width of the head (between the minor and the major axis of an elliptical disc, less where
        petals hide the band's silhouette), so ``mean`` inherits that low bias; ``front`` measures
        the maximum diameter directly.
    plant_id : str or None, keyword-only
        Identity when ``views`` is empty (default: the views' plant_id).
    occluded_gap : float, keyword-only
        With ``fuse="front"``: when the side view's diameter exceeds the front view's by more than
        this fraction, the front outline is taken to be mostly hidden (occlusion only ever shrinks
        a view's outline) and the side diameter is used; the row gets ``front_outline_occluded``.

    Returns
    -------
    PlantMeasurement
        ``view_diff_mm`` = side - front diameter, ``view_diff_pct`` relative to the front.

    Raises
    ------
    ValidationError
        Unknown ``fuse`` or views of different plants.
    """
    if fuse not in ("mean", "max", "front"):
        raise ValidationError(f"fuse_plant: fuse must be 'mean', 'max' or 'front', got {fuse!r}")
    ids = {v.plant_id for v in views}
    if len(ids) > 1:
        raise ValidationError(f"fuse_plant: views of several plants given: {sorted(ids)}")
    pid = plant_id if plant_id is not None else (next(iter(ids)) if ids else "")
    ok = [v for v in views if v.ok]
    d_front, u_front = _frames(ok, "front", "diameter")
    d_side, u_side = _frames(ok, "side", "diameter")
    thick, u_thick = _frames(ok, "side", "thickness")
    avail = [d for d in (d_front, d_side) if math.isfinite(d)]
    extra_flags: list[str] = []
    if not avail:
        diameter, source = float("nan"), "none"
    elif len(avail) == 1:
        diameter, source = avail[0], ("front" if math.isfinite(d_front) else "side")
    elif fuse == "front":
        diameter, source = d_front, "front"
        if d_side > d_front * (1.0 + occluded_gap):
            diameter, source = d_side, "side"
            extra_flags.append("front_outline_occluded")
    elif fuse == "mean":
        diameter, source = float(np.mean(avail)), "mean"
    else:
        diameter, source = (d_side, "side") if d_side > d_front else (d_front, "front")
    diff = d_side - d_front if (math.isfinite(d_side) and math.isfinite(d_front)) else float("nan")
    pct = 100.0 * diff / d_front if math.isfinite(diff) and d_front > 0 else float("nan")
    flags = ";".join([f"{v.view}:{f}" for v in views for f in v.flags.split(";") if f] + extra_flags)
    u_diameter = fused_uncertainty(source, front=(d_front, u_front), side=(d_side, u_side))["u_mm"]
    return PlantMeasurement(
        plant_id=pid,
        diameter_mm=diameter,
        thickness_mm=thick,
        diameter_front_mm=d_front,
        diameter_side_mm=d_side,
        diameter_u_mm=u_diameter,
        thickness_u_mm=u_thick,
        view_diff_mm=float(diff),
        view_diff_pct=float(pct),
        n_views=len(ok),
        fuse=fuse,
        flags=flags,
    )
