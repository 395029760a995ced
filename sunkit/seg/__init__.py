"""Segmentation: the MBLA-YOLO model, its training, prediction and metrics (the only torch-using subpackage).

Inference: :mod:`~sunkit.seg.predict` (:class:`~sunkit.seg.predict.PredictConfig`,
:class:`~sunkit.seg.predict.Predictor`, :func:`~sunkit.seg.predict.load_predictor`),
:mod:`~sunkit.seg.result` (what it returns), :mod:`~sunkit.seg.masks` (logits to masks at the original
resolution), :mod:`~sunkit.seg.tta` (test-time flip), :mod:`~sunkit.seg.refine` (second-stage edge
refiner) and :mod:`~sunkit.seg.weights` (weights files and the shipped paths).

``build_model`` and ``list_variants`` are loaded lazily so ``import sunkit.seg`` stays light.
"""

from __future__ import annotations

from typing import Any

__all__ = ["build_model", "list_variants"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from sunkit.seg import model

        return getattr(model, name)
    raise AttributeError(f"module 'sunkit.seg' has no attribute {name!r}")
