"""Standard uncertainty of each diameter and thickness: the budget, term by term.

Every number a view measures carries a standard uncertainty ``u`` (mm): the quadrature sum of the
terms below, each itself a standard uncertainty in mm computed from what that view's fit saw (its
depth, its pixel footprint, its residuals), never from a reference. The constants that scale the
terms are fields of :class:`sunkit.measure.MeasureConfig` (``u_*``); they were fixed on a tuning
set of synthetic plants measured from label masks, so that the truth lies within ±2u for 90-98 %
of the plants (``benchmarks/measurement.md``, "Uncertainty per number"). A segmentation model's
masks place their outlines less exactly than labels: ``MeasureConfig.for_masks("model")`` gives
the two boundary terms their own constants (1.0 px on the disc, 4.0 px on the band; the values
quoted below are the label masks'), chosen the same way on the same plants measured with the
shipped models (``benchmarks/measurement.md``, "A model's masks").

Front view, diameter D (the major axis of the ellipse fitted to the outer disc outline):

- ``boundary_mm`` = √2 · ``u_edge_disc_px`` · p: boundary localisation. p = z / fx is the pixel
  footprint (mm per pixel) at the disc's median depth z; each end of the diameter is an outline
  placed to within ``u_edge_disc_px`` pixels (0.12).
- ``depth_mm`` = (D / z) · σ_z / cos i · √(``u_depth_corr_px`` / N): depth noise at that range and
  incidence. σ_z is the robust scale of the disc-surface fit's residuals (the depth noise this
  capture has at its range and incidence, along the surface normal), i the angle between the disc
  normal and the optical axis (σ_z / cos i along the line of sight), N the interior depth points
  and ``u_depth_corr_px`` (25) the pixels over which the noise is correlated: a surface misplaced
  along the line of sight scales the outline by D / z. Small (hundredths of a mm) for these discs.
- ``fit_mm`` = r · √(8 / n): fit residuals. r is the RMS radial residual of the n outline points on
  the fitted ellipse; a semi-axis fitted to n points of residual r has a standard error of about
  r √(2 / n), and D is twice it.
- ``hidden_mm`` = ``u_hidden_outline`` · D · h / (1 - h): occlusion. h is the share of the outline
  that a nearer surface hides (left out of the fit, ``MeasureConfig.exclude_hidden_outline``); the
  shorter the visible arc, the less it fixes the ellipse's major axis (and below
  ``ellipse_min_visible`` the circle through the arc, a few per cent below the major axis of an
  elliptical disc, takes its place). Absent without hidden outline; ``u_hidden_outline`` (0.03) was
  fixed on front views of the tuning set with a nearer occluder painted over 5-65 % of the outline.

Side view, rim thickness T (the distance of the band's front and back boundary planes):

- ``boundary_mm`` = √2 · ``u_edge_band_px`` · p / sin ψ: the two boundary curves, each placed to
  within ``u_edge_band_px`` pixels (0.6), foreshortened by the angle ψ between the head axis and the
  line of sight (sin ψ floored at 0.3); p = distance / fx at the band's centroid.
- ``depth_mm`` = σ_r · |cot ψ| · √(``u_depth_corr_px`` / N): depth noise. σ_r is the robust scale of
  the band-surface fit's radial residuals; a misplaced band surface moves where the outline rays
  meet it along the line of sight, whose axial component is cot ψ.
- ``fit_mm`` = √(r_f² / n_f + r_b² / n_b) · √``u_plane_corr_points``: fit residuals, r the RMS axial
  residual of the n outline points on the front and on the back plane; neighbouring outline points
  are correlated over ``u_plane_corr_points`` (50) points, so a plane held by a few points is
  barely better than its residuals.
- ``axis_mm`` = ``u_axis_band`` · T (10 %) when the head axis came from the band alone (no disc
  surface visible, flag ``axis_from_band``), else 0: that axis is the least certain step.

Side view, diameter (the silhouette width): ``boundary_mm`` = √2 · ``u_edge_band_px`` · p;
``depth_mm`` = (D / F) · σ_r (F, the band's nearest distance across the axis, enters D linearly);
``width_mm`` = ``u_side_width`` · D (4 %): a side view sees one width of the head, between the
minor and the major axis of an elliptical disc and less where petals hide the band's flanks.

Fusion (:func:`frames_uncertainty`, :func:`fused_uncertainty`): several frames of one view (the
manifest's ``frame`` column) are combined by their median, robust to a frame gone wrong; its u is
√(Σ u_i²) / n in quadrature with the frames' spread c · s / √n (s: their sample standard deviation;
c = √(π/2), the median's efficiency against the mean, from three frames on; two frames' median is
their mean, c = 1). The plant's diameter takes the u of the value its rule picked (the
front view's, the side view's, or √(u_f² + u_s²) / 2 for ``mean``) in quadrature with the views'
disagreement beyond what their own u explain: ``disagreement_mm`` = √max(0, (Δ / 2)² - (u_f² +
u_s²) / 4), Δ the side minus the front diameter. The thickness comes from the side view alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "combine",
    "front_diameter_budget",
    "side_thickness_budget",
    "side_diameter_budget",
    "frames_uncertainty",
    "fused_uncertainty",
]

_MIN_SIN_PSI = 0.3  # floor of sin(angle between head axis and line of sight)


def combine(terms: dict[str, float]) -> dict[str, float]:
    """The budget with its quadrature sum.

    Parameters
    ----------
    terms : dict of str to float
        Named standard uncertainties, mm (0 for a term that does not apply).

    Returns
    -------
    dict of str to float
        ``terms`` and ``u_mm`` = √(Σ term²), mm; NaN when a term is not finite (an uncertainty that
        cannot be evaluated is not taken as zero).
    """
    out = {k: float(v) for k, v in terms.items()}
    out["u_mm"] = float(math.sqrt(sum(v * v for v in out.values())))
    return out


def front_diameter_budget(
    *,
    diameter_mm: float,
    depth_mm: float,
    fx_px: float,
    depth_noise_mm: float,
    tilt_deg: float,
    n_points: int,
    fit_rms_mm: float,
    n_fit: int,
    hidden_fraction: float = 0.0,
    config,
) -> dict[str, float]:
    """Uncertainty budget of a front view's disc diameter (module docstring: the terms).

    Parameters
    ----------
    diameter_mm : float
        The diameter D, mm.
    depth_mm : float
        Median depth z of the disc's interior points, mm.
    fx_px : float
        Focal length, pixels (p = z / fx mm per pixel).
    depth_noise_mm : float
        σ_z: robust scale of the disc-surface fit's residuals, mm.
    tilt_deg : float
        Angle between the disc normal and the optical axis, degrees (cos floored at 0.2).
    n_points : int
        Interior depth points of the fit.
    fit_rms_mm : float
        RMS radial residual of the outline points on the fitted ellipse, mm.
    n_fit : int
        Outline points on the fitted ellipse.
    hidden_fraction : float, keyword-only
        h: share of the outline hidden by a nearer surface and left out of the fit, in [0, 1)
        (0 = none; NaN counts as 0).
    config : MeasureConfig
        Supplies ``u_edge_disc_px``, ``u_depth_corr_px`` and ``u_hidden_outline``.

    Returns
    -------
    dict of str to float
        ``boundary_mm``, ``depth_mm``, ``fit_mm``, ``hidden_mm`` (only when ``hidden_fraction`` > 0)
        and their quadrature sum ``u_mm``, mm.

    Examples
    --------
    >>> from sunkit.measure import MeasureConfig
    >>> b = front_diameter_budget(diameter_mm=200.0, depth_mm=600.0, fx_px=600.0, depth_noise_mm=1.0,
    ...                           tilt_deg=0.0, n_points=2500, fit_rms_mm=0.5, n_fit=800,
    ...                           config=MeasureConfig())
    >>> round(b["boundary_mm"], 4), round(b["depth_mm"], 4), round(b["fit_mm"], 4)
    (0.1697, 0.0333, 0.05)
    """
    px_mm = depth_mm / fx_px
    h = min(float(hidden_fraction), 0.95) if math.isfinite(hidden_fraction) and hidden_fraction > 0 else 0.0
    cos_i = max(math.cos(math.radians(tilt_deg)), 0.2) if math.isfinite(tilt_deg) else 1.0
    terms = {
        "boundary_mm": math.sqrt(2.0) * config.u_edge_disc_px * px_mm,
        "depth_mm": diameter_mm / depth_mm * depth_noise_mm / cos_i
        * math.sqrt(config.u_depth_corr_px / max(n_points, 1)),
        "fit_mm": fit_rms_mm * math.sqrt(8.0 / max(n_fit, 1)),
    }
    if h > 0:
        terms["hidden_mm"] = config.u_hidden_outline * diameter_mm * h / (1.0 - h)
    return combine(terms)


def _sin_psi(axis: np.ndarray, centre_mm: np.ndarray) -> float:
    """sin of the angle between a unit axis and the line of sight to ``centre_mm`` (floored)."""
    sight = np.asarray(centre_mm, dtype=np.float64)
    sight = sight / np.linalg.norm(sight)
    cos = abs(float(np.dot(np.asarray(axis, dtype=np.float64), sight)))
    return max(math.sqrt(max(1.0 - cos * cos, 0.0)), _MIN_SIN_PSI)


def side_thickness_budget(
    *,
    thickness_mm: float,
    axis: np.ndarray,
    centre_mm: np.ndarray,
    fx_px: float,
    band_noise_mm: float,
    n_points: int,
    rms_front_mm: float,
    n_front: int,
    rms_back_mm: float,
    n_back: int,
    axis_from_band: bool,
    config,
) -> dict[str, float]:
    """Uncertainty budget of a side view's rim thickness (module docstring: the terms).

    Parameters
    ----------
    thickness_mm : float
        The thickness T, mm.
    axis : (3,) float
        Unit head axis, camera frame.
    centre_mm : (3,) float
        Centroid of the band's depth points, mm (its distance / fx is the pixel footprint).
    fx_px : float
        Focal length, pixels.
    band_noise_mm : float
        σ_r: robust scale of the band-surface fit's radial residuals, mm.
    n_points : int
        Band depth points.
    rms_front_mm, rms_back_mm : float
        RMS axial residuals of the outline points on the front and the back plane, mm (NaN when
        the thickness did not come from planes).
    n_front, n_back : int
        Outline points on each plane.
    axis_from_band : bool
        The head axis came from the band alone.
    config : MeasureConfig
        Supplies ``u_edge_band_px``, ``u_depth_corr_px``, ``u_plane_corr_points``, ``u_axis_band``.

    Returns
    -------
    dict of str to float
        ``boundary_mm``, ``depth_mm``, ``fit_mm``, ``axis_mm`` and their quadrature sum ``u_mm``.
    """
    c = np.asarray(centre_mm, dtype=np.float64)
    px_mm = float(np.linalg.norm(c)) / fx_px
    sin_psi = _sin_psi(axis, c)
    cot_psi = math.sqrt(max(1.0 - sin_psi * sin_psi, 0.0)) / sin_psi
    fit = 0.0
    if n_front > 0 and n_back > 0:
        fit = math.sqrt(rms_front_mm**2 / n_front + rms_back_mm**2 / n_back) * math.sqrt(config.u_plane_corr_points)
    return combine({
        "boundary_mm": math.sqrt(2.0) * config.u_edge_band_px * px_mm / sin_psi,
        "depth_mm": band_noise_mm * cot_psi * math.sqrt(config.u_depth_corr_px / max(n_points, 1)),
        "fit_mm": fit,
        "axis_mm": config.u_axis_band * thickness_mm if axis_from_band else 0.0,
    })


def side_diameter_budget(
    *,
    diameter_mm: float,
    centre_mm: np.ndarray,
    fx_px: float,
    nearest_mm: float,
    band_noise_mm: float,
    config,
) -> dict[str, float]:
    """Uncertainty budget of a side view's diameter (module docstring: the terms).

    Parameters
    ----------
    diameter_mm : float
        The side diameter D, mm.
    centre_mm : (3,) float
        Centroid of the band's depth points, mm.
    fx_px : float
        Focal length, pixels.
    nearest_mm : float
        F: the band's nearest distance from the camera across the axis, mm.
    band_noise_mm : float
        σ_r: robust scale of the band-surface fit's radial residuals, mm (NaN without a band fit).
    config : MeasureConfig
        Supplies ``u_edge_band_px`` and ``u_side_width``.

    Returns
    -------
    dict of str to float
        ``boundary_mm``, ``depth_mm``, ``width_mm`` and their quadrature sum ``u_mm``.
    """
    px_mm = float(np.linalg.norm(np.asarray(centre_mm, dtype=np.float64))) / fx_px
    return combine({
        "boundary_mm": math.sqrt(2.0) * config.u_edge_band_px * px_mm,
        "depth_mm": diameter_mm / nearest_mm * band_noise_mm if nearest_mm > 0 else float("nan"),
        "width_mm": config.u_side_width * diameter_mm,
    })


def frames_uncertainty(values: Sequence[float], u: Sequence[float]) -> tuple[float, float]:
    """Median of several frames of one view and its standard uncertainty (module docstring).

    Parameters
    ----------
    values : sequence of float
        The frames' values, mm (non-finite ones are left out).
    u : sequence of float
        Their standard uncertainties, mm (same length).

    Returns
    -------
    median, u_median : float
        The median (NaN without a finite value) and √(Σ u_i²) / n in quadrature with the frames'
        spread c · s / √n (s: the sample standard deviation, 0 for one frame; c = √(π/2) from three
        frames on, else 1), mm; ``u_median`` is NaN when a frame with a value has no finite u.
    """
    pairs = [(float(v), float("nan") if w is None else float(w))
             for v, w in zip(values, u, strict=True) if v is not None and math.isfinite(v)]
    if not pairs:
        return float("nan"), float("nan")
    v = np.array([p[0] for p in pairs])
    w = np.array([p[1] for p in pairs])
    n = len(v)
    c = math.sqrt(math.pi / 2) if n >= 3 else 1.0
    spread = c * float(np.std(v, ddof=1)) / math.sqrt(n) if n > 1 else 0.0
    return float(np.median(v)), float(math.sqrt(float(np.sum(w * w)) / n**2 + spread**2))


def fused_uncertainty(
    source: str, *, front: tuple[float, float], side: tuple[float, float]
) -> dict[str, float]:
    """Standard uncertainty of a plant's fused diameter (module docstring: the rule).

    Parameters
    ----------
    source : {"front", "side", "mean", "none"}
        Where the fused diameter came from: one view's value (``front`` or ``side``: the rules
        ``front`` and ``max``), the mean of both (``mean``), or nowhere (no view measured it).
    front, side : (float, float)
        Each view's (diameter, u), mm; NaN for a view that is missing or failed.

    Returns
    -------
    dict of str to float
        ``views_mm`` (the u of the rule's value), ``disagreement_mm`` (0 with one view) and their
        quadrature sum ``u_mm``, mm; all NaN for ``source="none"``.

    Raises
    ------
    ValueError
        Unknown ``source``, or a source view without a finite diameter.
    """
    (d_f, u_f), (d_s, u_s) = front, side
    if source == "none":
        return {"views_mm": float("nan"), "disagreement_mm": float("nan"), "u_mm": float("nan")}
    need = {"front": (d_f,), "side": (d_s,), "mean": (d_f, d_s)}
    if source not in need:
        raise ValueError(f"fused_uncertainty: source must be front, side, mean or none, got {source!r}")
    if not all(math.isfinite(d) for d in need[source]):
        raise ValueError(f"fused_uncertainty: source {source!r} needs a finite diameter from that view")
    views = {"front": u_f, "side": u_s, "mean": math.sqrt(u_f**2 + u_s**2) / 2.0}[source]
    dis = 0.0
    if math.isfinite(d_f) and math.isfinite(d_s):
        dis = math.sqrt(max(0.0, ((d_s - d_f) / 2.0) ** 2 - (u_f**2 + u_s**2) / 4.0))
    return combine({"views_mm": views, "disagreement_mm": dis})
