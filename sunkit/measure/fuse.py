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


def _front_arc(views: list[ViewMeasurement]) -> float:
    """The median visible outline arc of the measured front views (NaN when none states one)."""
    arcs = [v.outline_visible_arc for v in views if v.view == "front" and math.isfinite(v.outline_visible_arc)]
    return float(np.median(arcs)) if arcs else float("nan")


DISAGREE_RULES = ("front", "larger", "front_unless_occluded", "front_unless_elongated")
"""What two disagreeing views give (:func:`fuse_plant`'s ``disagree_rule``)."""


def fuse_plant(
    views: list[ViewMeasurement], *, fuse: str = "mean", plant_id: str | None = None, occluded_gap: float = 0.15,
    min_front_arc: float = 0.5, disagree_k: float = 3.0, disagree_floor: float = 0.12,
    disagree_rule: str = "front_unless_elongated", min_front_axis_ratio: float = 0.8,
    withhold_ambiguous: bool = False, withhold_larger_side: bool = False, withhold_far_apart: float | None = 0.5,
) -> PlantMeasurement:
    """Fuse the view measurements of one plant.

    The front view gives the diameter; the side view gives the rim thickness and a second
    diameter (the band's lateral extent). Failed views are ignored. Several views of one kind (frames)
    are combined first, by their median. Each fused number carries a standard uncertainty (``diameter_u_mm``,
    ``thickness_u_mm``): the frames' mean's u with their spread, then the fusion rule's u with the
    views' disagreement, in quadrature (:func:`sunkit.measure.uncertainty.fused_uncertainty`).

    Two rules come before ``fuse`` when both views measured a diameter, and the row says why in
    ``diameter_source`` / ``diameter_reason``:

    - **a mostly hidden front outline**: when the front view's visible outline arc
      (``outline_visible_arc``) is below ``min_front_arc``, the side view's diameter is used
      (reason ``front_outline_hidden``, flag ``front_outline_occluded``); an ellipse through
      less than half the outline errs more than a side view does (tuning set: 3-8 % against 2.7 %).
    - **views that disagree**: when ``|d_front - d_side| > disagree_k x sqrt(u_front² + u_side²)``
      and more than ``disagree_floor`` of the larger diameter (a side view legitimately reads a
      few per cent low), the row gets the flag ``views_disagree`` and ``disagree_rule`` says
      which diameter is used (reason ``views_disagree``): by default the front view's, since a
      neighbour merged into the side view's band inflates it, unless the front's fitted ellipse
      is elongated (a partly hidden outline that the visible-arc rule missed): then the larger.
      A view without a finite u is judged by the floor alone.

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
        With ``fuse="front"`` and ``disagree_rule="larger"``: when the side view's diameter exceeds
        the front view's by more than this fraction, the front outline is taken to be mostly hidden
        and the side diameter is used; the row gets ``front_outline_occluded`` (reason
        ``side_larger``). It also sets when a side value taken is flagged ``front_outline_occluded``.
    min_front_arc : float, keyword-only
        Visible front outline arc, in [0, 1], below which the side view's diameter is used (0 = never).
    disagree_k : float, keyword-only
        Disagreement threshold in combined standard uncertainties (> 0).
    disagree_floor : float, keyword-only
        Relative disagreement floor, a fraction of the larger diameter (>= 0).
    disagree_rule : {"front_unless_elongated", "front", "larger", "front_unless_occluded"}, keyword-only
        What two disagreeing views give. ``front``: the front view's diameter whenever its visible
        outline arc is at least ``min_front_arc``, the disagreement flagged.
        ``larger``: the larger diameter, and with ``fuse="front"`` a side diameter more than
        ``occluded_gap`` above the front's replaces it (occlusion only shrinks an outline); the rule
        before field scenes, where a neighbour merged into the side view inflates it (field tuning
        sets, model masks: diameter MAPE 6.91 % with ``larger``, 3.86 % with ``front``; the default
        tuning sets identical; ``benchmarks/field.md``). ``front_unless_occluded``: ``larger`` when
        the front view is flagged ``outline_occluded``, else ``front``. ``front_unless_elongated``:
        ``larger`` when the front view's fitted ellipse has an axis ratio (minor / major) below
        ``min_front_axis_ratio`` (an ellipse through part of an outline), else ``front``; the
        default, chosen on the tuning sets (default scenes, 533 plants with label masks: diameter
        MAPE 0.207 % as ``larger``, against 0.265 % for ``front``; field scenes 3.86 % as
        ``front``, against 6.91 % for ``larger``).
    min_front_axis_ratio : float, keyword-only
        See ``disagree_rule``, in (0, 1].
    withhold_ambiguous : bool, keyword-only
        A diameter that would come from one view only, that view flagged ``target_ambiguous``
        (two heads about as likely to be the plant, and no second view to confirm which), is
        withheld: NaN, ``diameter_source`` ``none``, ``diameter_reason`` ``only_view_ambiguous``.
    withhold_larger_side : bool, keyword-only
        When the two views disagree (``views_disagree``), the plant keeps the front view's diameter
        and the side view's diameter is the larger, the side view is taken to have measured another
        head's width (a side view sees one width of the head, less where it is hidden) and its
        thickness is withheld: ``thickness_mm`` and ``thickness_u_mm`` NaN, flag
        ``thickness_withheld_side_larger``. Off by default (``benchmarks/field.md``, "A side view
        larger than its front").
    withhold_far_apart : float or None, keyword-only
        When the two views disagree (``views_disagree``) and their diameters lie more than this
        fraction of the front view's diameter apart, one of them has measured another head, and the
        side view's thickness cannot be told to be the plant's: it is withheld (``thickness_mm`` and
        ``thickness_u_mm`` NaN, flag ``thickness_withheld_views_far_apart``). Default 0.5, chosen
        on four field and four default tuning sets (``benchmarks/field.md``, "Two views more than
        half apart"); None: never.

    Returns
    -------
    PlantMeasurement
        ``view_diff_mm`` = side - front diameter, ``view_diff_pct`` relative to the front;
        ``diameter_source`` and ``diameter_reason`` say which value was taken and why.

    Raises
    ------
    ValidationError
        Unknown ``fuse``, views of different plants or thresholds out of range.
    """
    if fuse not in ("mean", "max", "front"):
        raise ValidationError(f"fuse_plant: fuse must be 'mean', 'max' or 'front', got {fuse!r}")
    if not 0.0 <= min_front_arc <= 1.0:
        raise ValidationError(f"fuse_plant: min_front_arc must be a fraction in [0, 1], got {min_front_arc}")
    if not 0.0 < min_front_axis_ratio <= 1.0:
        raise ValidationError(f"fuse_plant: min_front_axis_ratio must be in (0, 1], got {min_front_axis_ratio}")
    if withhold_far_apart is not None and not withhold_far_apart > 0:
        raise ValidationError(f"fuse_plant: withhold_far_apart must be a fraction > 0 or None, got {withhold_far_apart}")
    if disagree_rule not in DISAGREE_RULES:
        raise ValidationError(f"fuse_plant: disagree_rule must be one of {DISAGREE_RULES}, got {disagree_rule!r}")
    if not disagree_k > 0 or not disagree_floor >= 0:
        raise ValidationError(
            f"fuse_plant: disagree_k must be > 0 and disagree_floor >= 0, got {disagree_k} and {disagree_floor}"
        )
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
    reason = ""
    if not avail:
        diameter, source, reason = float("nan"), "none", "no_view"
    elif len(avail) == 1:
        diameter, source = avail[0], ("front" if math.isfinite(d_front) else "side")
        reason = "only_front" if source == "front" else "only_side"
        if withhold_ambiguous and any("target_ambiguous" in v.flags.split(";") for v in ok if v.view == source):
            diameter, source, reason = float("nan"), "none", "only_view_ambiguous"
    else:
        trust_front = _trust_front(ok, disagree_rule, min_front_axis_ratio)
        diameter, source, reason = _two_views(d_front, d_side, fuse, math.inf if trust_front else occluded_gap)
        u_both = math.sqrt(u_front**2 + u_side**2)
        gap = abs(d_front - d_side)
        if gap > disagree_floor * max(d_front, d_side) and not (math.isfinite(u_both) and gap <= disagree_k * u_both):
            extra_flags.append("views_disagree")
            if trust_front:
                diameter, source, reason = d_front, "front", "views_disagree"
            elif d_side > d_front:  # the front outline is taken as hidden
                diameter, source = d_side, "side"
                reason = reason if reason == "side_larger" else "views_disagree"
            else:
                diameter, source, reason = d_front, "front", "views_disagree"
        arc = _front_arc(ok)
        if math.isfinite(arc) and arc < min_front_arc:
            diameter, source, reason = d_side, "side", "front_outline_hidden"
        if source == "side" and (reason in ("front_outline_hidden", "side_larger") or d_side > d_front * (
                1.0 + occluded_gap) or "views_disagree" in extra_flags):
            extra_flags.append("front_outline_occluded")
        if (withhold_larger_side and "views_disagree" in extra_flags and source == "front" and d_side > d_front
                and math.isfinite(thick)):
            thick, u_thick = float("nan"), float("nan")
            extra_flags.append("thickness_withheld_side_larger")
        if (withhold_far_apart is not None and "views_disagree" in extra_flags and math.isfinite(thick)
                and abs(d_side - d_front) > withhold_far_apart * d_front):
            thick, u_thick = float("nan"), float("nan")
            extra_flags.append("thickness_withheld_views_far_apart")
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
        diameter_source=source,
        diameter_reason=reason,
    )


def _trust_front(ok: list[ViewMeasurement], rule: str, min_axis_ratio: float) -> bool:
    """Whether ``rule`` keeps the front view's diameter against a disagreeing side view."""
    fronts = [v for v in ok if v.view == "front"]
    if rule == "front_unless_occluded":
        return not any("outline_occluded" in v.flags.split(";") for v in fronts)
    if rule == "front_unless_elongated":
        ratios = [v.ellipse_minor_mm / v.ellipse_major_mm for v in fronts
                  if math.isfinite(v.ellipse_minor_mm) and math.isfinite(v.ellipse_major_mm) and v.ellipse_major_mm > 0]
        return not any(r < min_axis_ratio for r in ratios)
    return rule == "front"


def _two_views(d_front: float, d_side: float, fuse: str, occluded_gap: float) -> tuple[float, str, str]:
    """The fusion rule ``fuse`` on two finite view diameters: (diameter, source, reason)."""
    if fuse == "front":
        if d_side > d_front * (1.0 + occluded_gap):
            return d_side, "side", "side_larger"
        return d_front, "front", "fuse_front"
    if fuse == "mean":
        return float(np.mean([d_front, d_side])), "mean", "fuse_mean"
    return (d_side, "side", "fuse_max") if d_side > d_front else (d_front, "front", "fuse_max")
