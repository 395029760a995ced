"""Segmentation: the MBLA-YOLO model, its training, prediction and metrics (the only torch-using subpackage).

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
