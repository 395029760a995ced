"""Loading a weights file for a backend: the model, and the predictor settings the file stores.

:func:`sunkit.seg.predict.load_predictor` reads weights through :func:`load_model_file` (ONNX from
the cache without torch, else torch, BatchNorm folded) and finds the default refiner with
:func:`matching_default_refiner`.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from sunkit.provenance import hash_file
from sunkit.seg.result import Refiner
from sunkit.seg.threads import sync_torch_threads
from sunkit.seg.weights import DEFAULT_REFINER

__all__ = ["load_model_file", "matching_default_refiner"]

logger = logging.getLogger("sunkit.seg.predict")


def load_model_file(path: Path, backend: str) -> tuple[Any, dict[str, Any]]:
    """The model of a weights file for ``backend`` and the predictor settings its file stores
    (``imgsz``, ``classes`` or None, ``zoom`` bool). ONNX from the cache needs no torch; otherwise the
    weights are loaded with torch (BatchNorm folded: the same eval outputs, faster) and, for ONNX,
    exported once."""
    if backend == "onnx":
        from sunkit.seg.onnx_backend import cached_onnx_model

        cached = cached_onnx_model(path)
        if cached is not None:
            return cached
    from sunkit.seg.weights import load_weights  # torch

    model, meta = load_weights(path)
    sync_torch_threads()
    if hasattr(model, "fuse"):
        model.fuse()
    meta = dict(meta or {})
    classes = _meta_get(meta, "classes")
    stored = {"imgsz": _meta_get(meta, "imgsz"), "classes": None if classes is None else [int(c) for c in classes],
              "zoom": float(_meta_get(meta, "zoom") or 0.0) > 0}
    if int(meta.get("in_channels", 3)) != 3:  # absent from 3-channel files and their cached settings
        stored["in_channels"] = int(meta["in_channels"])
    if backend == "onnx":
        from sunkit.seg.onnx_backend import onnx_model_for

        model = onnx_model_for(path, model, info=stored)
    return model, stored


def matching_default_refiner(weights: Path, device: str, refiner: Path = DEFAULT_REFINER) -> Refiner | None:
    """The refiner file ``refiner`` (default :data:`DEFAULT_REFINER`) loaded, when it exists and
    records ``weights``'s SHA-256; else None."""
    if not Path(refiner).is_file():
        return None
    from sunkit.seg.refine.model import load_refiner  # torch: only with a refiner

    ref = load_refiner(refiner, device=device)
    if ref.meta.get("weights_sha256") != hash_file(weights):
        logger.info("%s: not trained on %s; no refiner", refiner, weights)
        return None
    return ref


def _meta_get(meta: dict, key: str):
    """``key`` of a weights file's metadata: at its top level, else in its training config (whose
    augmentation fields are nested under ``augment``; older files have them at the config's top)."""
    if key in meta:
        return meta[key]
    for sub in ("config", "train_config", "cfg"):
        inner = meta.get(sub)
        if isinstance(inner, dict):
            if key in inner:
                return inner[key]
            if isinstance(inner.get("augment"), dict) and key in inner["augment"]:
                return inner["augment"][key]
    return None
