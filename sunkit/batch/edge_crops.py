"""A side view measured once per edge crop or zoom crop, the measurement of the median thickness kept.

With ``PredictConfig.edge_crop_fusion="median"`` and several ``edge_crop_scales``, the predictor
keeps each further crop's disc edge apart (:func:`sunkit.batch.heads.model_masks`, its
``edge_variants``): the same disc surface, another crop's band. With
``PredictConfig.zoom_margin_variants`` each variant is a further zoom margin's masks, disc surface
and band both. Where the model's band outline falls moves with the crop, partly independently of the
band itself (``benchmarks/segmentation.md``, "How much of the thickness error is where the crop
falls"), so :func:`measure_members` measures the view once per crop and keeps the whole measurement
(numbers, geometry, flags) whose thickness is the median of those that gave one, flagged
``edge_crops_median`` or ``zoom_crops_median``. When fewer than a majority of the crops give a
thickness, the zoom crop's own measurement stands.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sunkit import measure
from sunkit.errors import MeasurementError
from sunkit.measure.config import MeasureConfig
from sunkit.measure.results import ViewMeasurement

__all__ = ["measure_members"]


def measure_members(capture, masks: np.ndarray, heads: dict | None, *, view: str, config: MeasureConfig | None,
                    polygons=None) -> tuple[ViewMeasurement, np.ndarray]:
    """:func:`sunkit.measure.measure_view` of a capture's masks, or of each edge crop's.

    Parameters
    ----------
    capture : sunkit.io.Capture
        The capture (images, intrinsics).
    masks : (2, H, W) bool
        Its class masks (the zoom crop's disc edge with model masks).
    heads : dict or None
        What the model's first pass saw (:func:`sunkit.batch.heads.model_masks`); its
        ``edge_variants``, when present, are the masks of the further edge crops.
    view : {"front", "side"}, keyword-only
    config : MeasureConfig or None, keyword-only
        Passed to ``measure_view``.
    polygons : list of LabelInstance or None, keyword-only
        Sub-pixel outlines of label masks (never with edge variants).

    Returns
    -------
    measurement : ViewMeasurement
        Lengths in mm: the masks' own measurement, or the edge crop of median thickness's
        (flag ``edge_crops_median``).
    masks : (2, H, W) bool
        The masks that measurement was made from.

    Raises
    ------
    MeasurementError
        As ``measure_view``, from the zoom crop's masks, unless a majority of the crops measured.
    """
    variants = (heads or {}).get("edge_variants") or []
    if not variants:
        return measure.measure_view(capture, masks, view=view, config=config, polygons=polygons), masks
    members: list[tuple[ViewMeasurement | None, np.ndarray]] = []
    error = None
    for m in [masks, *variants]:
        try:
            members.append((measure.measure_view(capture, m, view=view, config=config), m))
        except MeasurementError as exc:
            error = error or exc
            members.append((None, m))
    with_thickness = sorted((float(r.thickness_mm), k) for k, (r, _) in enumerate(members)
                            if r is not None and r.ok and np.isfinite(r.thickness_mm))
    if 2 * len(with_thickness) <= len(members):  # no majority: the zoom crop's own measurement
        if members[0][0] is None:
            raise error
        return members[0]
    chosen, chosen_masks = members[with_thickness[(len(with_thickness) - 1) // 2][1]]
    flags = [f for f in chosen.flags.split(";") if f] + [(heads or {}).get("variants_flag", "edge_crops_median")]
    return dataclasses.replace(chosen, flags=";".join(flags)), chosen_masks
