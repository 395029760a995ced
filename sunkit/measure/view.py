"""The per-capture measurement: masks + depth -> one ViewMeasurement.

A front view (class 0, disc surface) gives the disc diameter (:func:`sunkit.measure.front.measure_front`);
a side view (class 1, disc edge; class 0 when visible) gives the rim thickness and the diameter
(:func:`sunkit.measure.side.measure_side`). Both first drop stray mask fragments
(:func:`sunkit.measure.fragments.drop_stray_fragments`) and work in the window around the masks
(:class:`sunkit.measure.window.ViewWindow`).

Failures that leave no trustworthy number (empty mask, no depth in the mask, no edge visible in a
side view, a fit that does not converge, an implausible size) are *returned* as a ViewMeasurement
with ``status="failed"`` and the reason in ``error``; :func:`measure_view` raises only for
malformed arguments (``ValidationError``: wrong mask shape, unknown view).
"""

from __future__ import annotations

import logging

import numpy as np

from sunkit.errors import MeasurementError, ValidationError
from sunkit.measure.config import MeasureConfig
from sunkit.measure.fragments import drop_stray_fragments
from sunkit.measure.front import measure_front
from sunkit.measure.results import ViewMeasurement
from sunkit.measure.side import measure_side
from sunkit.measure.window import ViewWindow, mask_box, mask_window, window_pad_px

__all__ = ["measure_view"]

log = logging.getLogger(__name__)


def measure_view(
    capture,
    masks: np.ndarray,
    *,
    view: str,
    config: MeasureConfig | None = None,
    polygons=None,
) -> ViewMeasurement:
    """Measure one capture: disc diameter (front) or rim thickness and diameter (side).

    Parameters
    ----------
    capture : sunkit.io.Capture
        Colour, uint16 depth and intrinsics (depth_scale converts to mm).
    masks : (C, H, W) bool, C >= 2
        Class 0 disc_surface, class 1 disc_edge (either may be empty), e.g. from
        ``sunkit.io.rasterize_labels``.
    view : {"front", "side"}, keyword-only
    config : MeasureConfig or None, keyword-only
        Parameters (None = the class defaults, those of a model's masks; label masks measure best
        with ``MeasureConfig.for_masks("labels")``, what ``sunkit measure --masks labels`` uses).
    polygons : dict or list or None, keyword-only
        Optional sub-pixel outlines: ``{cls: [(K, 2) normalised polygon, ...]}`` or the list of
        ``LabelInstance`` the masks were rasterised from. When given, region boundaries come from
        them instead of the masks' pixel cracks (masks still select the depth pixels).

    Returns
    -------
    ViewMeasurement
        ``status="ok"`` with the numbers, or ``status="failed"`` with ``error`` saying why (no
        exception for measurement failures). ``flags`` lists quality warnings either way.

    Raises
    ------
    ValidationError
        ``view`` is not front/side, or ``masks`` does not have shape (C >= 2, H, W) of the capture.
    """
    if view not in ("front", "side"):
        raise ValidationError(f"measure_view: view must be 'front' or 'side', got {view!r}")
    cfg = config if config is not None else MeasureConfig()
    m = np.asarray(masks)
    h, w = capture.depth.shape
    if m.ndim != 3 or m.shape[0] < 2 or m.shape[1:] != (h, w):
        raise ValidationError(
            f"measure_view: masks must have shape (2, {h}, {w}) (class 0 disc_surface, 1 disc_edge), got {m.shape}"
        )
    m = m.astype(bool)
    pid = "" if capture.plant_id is None else str(capture.plant_id)
    # one crop and one depth-to-mm conversion per capture: the measuring window (the masks' box grown
    # by its pad) holds the depth in mm; stray fragments are labelled in the box grown by 1 px inside it
    box = mask_box(m)
    wy0, wy1, wx0, wx1 = mask_window(m, window_pad_px(cfg), box)
    depth_mm = capture.depth[wy0:wy1, wx0:wx1].astype(np.float64) * capture.intrinsics.mm_per_unit
    y0, y1, x0, x1 = mask_window(m, 1, box)
    win, polygons, n_stray = drop_stray_fragments(
        m[:, y0:y1, x0:x1], depth_mm[y0 - wy0 : y1 - wy0, x0 - wx0 : x1 - wx0], capture.intrinsics.fx, polygons,
        mm_per_unit=1.0, margin=cfg.stray_margin, image_size=(w, h), origin=(x0, y0),
        drop_no_depth=cfg.stray_drop_no_depth,
    )
    if n_stray:  # the masks shrink: their window is found again (inside the first one)
        m = m.copy()
        m[:, y0:y1, x0:x1] = win
        box = None
    run = ViewWindow(capture, m, view, cfg, polygons, depth_mm=depth_mm, depth_origin=(wx0, wy0), box=box)
    if n_stray:
        run.flag("stray_fragments_dropped")
    common = dict(plant_id=pid, view=view, method=_method(cfg, view), params=cfg.to_dict())
    try:
        out = measure_front(run) if view == "front" else measure_side(run)
    except MeasurementError as e:
        log.info("%s/%s failed: %s", pid, view, e)
        return ViewMeasurement(
            status="failed", error=str(e), flags=";".join(run.flags), n_points=run.n_points,
            fill_fraction=run.fill_fraction, **common,
        )
    except np.linalg.LinAlgError as e:
        return ViewMeasurement(
            status="failed", error=f"numerical failure in a fit: {e}", flags=";".join(run.flags),
            n_points=run.n_points, fill_fraction=run.fill_fraction, **common,
        )
    out.pop("n_sectors", None)
    return ViewMeasurement(
        n_points=run.n_points, flags=";".join(run.flags), fill_fraction=run.fill_fraction, **out, **common
    )


def _method(cfg: MeasureConfig, view: str) -> str:
    """The ``method`` column: the chain's choices of ``cfg`` for this view."""
    if view == "front":
        return f"boundary={cfg.boundary};surface={cfg.surface};diameter={cfg.diameter_method}"
    return (
        f"boundary={cfg.boundary};axis={cfg.axis};band={cfg.band_model};thickness={cfg.thickness_method};"
        f"diameter={cfg.side_diameter_method}"
    )
