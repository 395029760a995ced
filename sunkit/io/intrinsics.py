"""Pinhole intrinsics of an RGB-D camera (the data contract's intrinsics JSON)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sunkit.errors import DataFileError, IntrinsicsError

__all__ = ["Intrinsics", "read_intrinsics", "write_intrinsics"]

_REQUIRED = ("width", "height", "fx", "fy", "cx", "cy", "depth_scale")


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the depth-aligned colour image.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels (> 0).
    cx, cy : float
        Principal point in pixels (pixel centres at integer coordinates, OpenCV convention).
    depth_scale : float
        Metres per depth unit (0.001 for RealSense D4xx: one unit is one millimetre).
    distortion : dict or None
        Optional ``{"model": str, "coeffs": [float, ...]}``; carried, not applied.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale: float = 0.001
    distortion: dict | None = None

    def __post_init__(self) -> None:
        _check(self, source="Intrinsics")

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the conventional name of the camera matrix
        """Camera matrix, (3, 3) float64, pixels."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def mm_per_unit(self) -> float:
        """Millimetres per depth unit (``depth_scale * 1000``)."""
        return self.depth_scale * 1000.0

    def to_dict(self) -> dict[str, Any]:
        """The contract's JSON fields (``distortion`` only when set)."""
        d = asdict(self)
        if d["distortion"] is None:
            d.pop("distortion")
        return d


def _check(intr: Intrinsics, *, source: str) -> None:
    for name in ("width", "height"):
        v = getattr(intr, name)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
            raise IntrinsicsError(f"{source}: field '{name}' must be a positive integer, got {v!r}")
    for name in ("fx", "fy", "depth_scale"):
        v = getattr(intr, name)
        if not isinstance(v, (int, float, np.floating, np.integer)) or isinstance(v, bool):
            raise IntrinsicsError(f"{source}: field '{name}' must be a number, got {v!r}")
        if not math.isfinite(v) or v <= 0:
            what = "focal length" if name in ("fx", "fy") else "depth scale"
            raise IntrinsicsError(f"{source}: field '{name}' ({what}) must be positive and finite, got {v!r}")
    for name in ("cx", "cy"):
        v = getattr(intr, name)
        if not isinstance(v, (int, float, np.floating, np.integer)) or isinstance(v, bool) or not math.isfinite(v):
            raise IntrinsicsError(f"{source}: field '{name}' must be a finite number, got {v!r}")
    if intr.distortion is not None:
        d = intr.distortion
        if not isinstance(d, dict) or "model" not in d or "coeffs" not in d:
            raise IntrinsicsError(
                f"{source}: field 'distortion' must be {{'model': ..., 'coeffs': [...]}}, got {d!r}"
            )


def read_intrinsics(path: str | Path) -> Intrinsics:
    """Read an intrinsics JSON; RealSense's ``ppx``/``ppy`` are accepted for ``cx``/``cy``.

    Raises
    ------
    DataFileError
        The file is missing or is not valid JSON.
    IntrinsicsError
        A key is missing or a value is impossible (non-positive focal length, ...).
    """
    path = Path(path)
    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError:
        raise DataFileError(f"{path}: intrinsics file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DataFileError(f"{path}: not a readable intrinsics JSON ({e})") from None
    if not isinstance(raw, dict):
        raise IntrinsicsError(f"{path}: expected a JSON object, got {type(raw).__name__}")
    raw = dict(raw)
    for ours, theirs in (("cx", "ppx"), ("cy", "ppy")):
        if ours not in raw and theirs in raw:
            raw[ours] = raw.pop(theirs)
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        raise IntrinsicsError(
            f"{path}: missing key(s) {', '.join(repr(k) for k in missing)}; "
            f"expected {', '.join(_REQUIRED)} (cx/cy may be given as ppx/ppy)"
        )
    kw = {k: raw[k] for k in _REQUIRED}
    for k in ("width", "height"):
        if isinstance(kw[k], float) and kw[k].is_integer():
            kw[k] = int(kw[k])
    try:
        return Intrinsics(**kw, distortion=raw.get("distortion"))
    except IntrinsicsError as e:
        raise IntrinsicsError(f"{path}: {str(e).split(': ', 1)[1]}") from None


def write_intrinsics(path: str | Path, intrinsics: Intrinsics) -> None:
    """Write ``intrinsics`` as the contract's JSON (sorted keys, stable bytes)."""
    Path(path).write_text(json.dumps(intrinsics.to_dict(), indent=2, sort_keys=True) + "\n")
