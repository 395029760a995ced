"""The target head's masks of a model-mask capture, and what the first pass saw.

:func:`model_masks` runs the predictor on one capture with the target choice of
:mod:`sunkit.seg.target` (the capture's depth and intrinsics) and returns the target's class masks
and the number of heads seen; :func:`with_heads` writes that into the view's measurement (its
``n_heads`` and the flag ``target_ambiguous``).
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any

import numpy as np

from sunkit.io import Capture
from sunkit.measure.results import ViewMeasurement

__all__ = ["model_masks", "with_heads"]


def model_masks(predictor: Any, capture: Capture, view: str, *, runner_up: bool = False,
                close_call: bool = False) -> tuple[np.ndarray, dict | None]:
    """The capture's ``(2, H, W)`` model masks and what the first pass saw: ``{"n_heads": int,
    "ambiguous": bool}`` (None from a predictor without a zooming first pass), with
    ``"edge_variants"``, a list of ``(2, H, W)`` masks, one per further edge crop or zoom margin, when
    the predictor keeps them apart (``PredictConfig.edge_crop_fusion="median"`` or
    ``zoom_margin_variants``, side views; ``"variants_flag"`` the flag of their median). With
    ``PredictConfig.target="central"`` the masks are the target head's (:mod:`sunkit.seg.target`);
    with ``runner_up`` also, those of the head the choice ranked second
    (:func:`sunkit.seg.target.choose_runner_up`); with ``close_call``, a close call is measured (its
    choice, or with ``runner_up`` its runner-up) rather than failed as indistinct
    (``TargetRule.indistinct_deg`` 0; :func:`sunkit.batch.rechoose.resolve_indistinct`)."""
    cfg = getattr(predictor, "config", None)  # a stand-in predictor may have none
    if cfg is None or not cfg.zoom:
        extra = {"depth_mm": capture.depth_mm()} if getattr(predictor, "needs_depth", False) else {}
        return np.asarray(predictor.predict(capture.color, view=view, **extra).masks), None
    from sunkit.seg.target import (
        TargetRule,
        choose_runner_up,
        choose_target,
        distinct_heads,
        select_target_instances,
    )

    rule = TargetRule(conf=cfg.conf, centre_look_deg=cfg.centre_look_deg, **({"indistinct_deg": 0.0} if close_call else {}))
    look = partial(predictor.centre_look_pass, capture.color) if cfg.centre_look and hasattr(
        predictor, "centre_look_pass") else None
    depth_mm = capture.depth_mm()
    central = cfg.target == "central"
    pinhole = (capture.intrinsics.fx, capture.intrinsics.fy, capture.intrinsics.cx, capture.intrinsics.cy)
    seen: list = []

    def choose(first):
        if not central:  # target "top": count the heads, zoom on the top detection
            seen.append(len(distinct_heads(first, depth_mm, pinhole, rule)))
            return None
        head, pool = (choose_runner_up if runner_up else choose_target)(first, depth_mm, *pinhole, rule, look)
        seen.append(head)
        if head.index is not None and cfg.join_same_head:
            return head.zoom_box(pool)
        return head.index if pool is first else pool.head_box(index=head.index)

    extra = {"depth_mm": depth_mm} if getattr(predictor, "needs_depth", False) else {}
    variants: list | None = None
    margins = cfg.zoom_margin_variants
    if view != "front" and (margins or (cfg.edge_crop_fusion == "median" and len(cfg.edge_crop_scales) > 1)):
        extra["variants"] = variants = []
    flag = "zoom_crops_median" if margins else "edge_crops_median"
    result = predictor.predict(capture.color, view=view, choose=choose, **extra)
    if not central:
        return np.asarray(result.masks), {"n_heads": seen[0], "ambiguous": False,
                                          **_edge_variants([np.asarray(v.masks) for v in variants or []], flag)}
    head = seen[0]

    def target(res):
        return np.asarray(res.masks if head.index is None else select_target_instances(res, head, depth_mm)[0])

    return target(result), {"n_heads": head.n_heads, "ambiguous": head.ambiguous,
                            **_edge_variants([target(v) for v in variants or []], flag)}


def _edge_variants(masks: list[np.ndarray], flag: str) -> dict:
    """``{"edge_variants": masks, "variants_flag": flag}`` when there are any (each ``(2, H, W)`` bool:
    the capture's masks with a further edge crop's disc edge, ``PredictConfig.edge_crop_fusion=
    "median"``, or a further zoom margin's masks, ``PredictConfig.zoom_margin_variants``; ``flag``
    names the median's kind), else ``{}``."""
    return {"edge_variants": masks, "variants_flag": flag} if masks else {}


def with_heads(measurement: ViewMeasurement, heads: dict | None) -> ViewMeasurement:
    """``measurement`` with the first pass's head count and, when the target was a close call, the
    flag ``target_ambiguous``."""
    if heads is None:
        return measurement
    flags = [f for f in measurement.flags.split(";") if f]
    if heads["ambiguous"] and "target_ambiguous" not in flags:
        flags.append("target_ambiguous")
    return dataclasses.replace(measurement, n_heads=int(heads["n_heads"]), flags=";".join(flags))
