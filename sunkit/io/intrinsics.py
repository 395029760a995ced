"""Pinhole intrinsics of an RGB-D camera (the data contract's intrinsics JSON).

Two spellings of one JSON object are read:

- the contract's own: ``width, height, fx, fy, cx, cy, depth_scale`` and an optional
  ``distortion: {"model": ..., "coeffs": [...]}``;
- RealSense's ``rs2_intrinsics`` fields: ``width, height, ppx, ppy, fx, fy, model, coeffs``, with the
  depth scale (metres per depth unit) as a ``depth_scale`` key or given separately
  (``read_intrinsics(path, depth_scale=...)``, ``sunkit import intrinsics FILE --depth-scale S``).

sunkit back-projects with the pinhole model and applies no lens distortion. A distortion that is
not the identity (non-zero Brown-Conrady coefficients, or a fisheye model) is therefore refused
with an :class:`~sunkit.errors.IntrinsicsError` naming the file, never carried silently: undistort
the images first (``sunkit import realsense`` does so for a RealSense recording) and write zero
coefficients.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sunkit.errors import DataFileError, IntrinsicsError

__all__ = ["DISTORTION_MODELS", "Intrinsics", "normalize_distortion", "read_intrinsics", "write_intrinsics"]

_REQUIRED = ("width", "height", "fx", "fy", "cx", "cy", "depth_scale")

# rs2_distortion, in the SDK's enum order (an integer model is read as this index)
_RS2_MODELS = ("none", "modified_brown_conrady", "inverse_brown_conrady", "ftheta", "brown_conrady",
               "kannala_brandt4")
# models that are the identity when every coefficient is zero ("plumb_bob"/"radtan": ROS names)
_POLYNOMIAL = ("brown_conrady", "inverse_brown_conrady", "modified_brown_conrady", "plumb_bob", "radtan")
_FISHEYE = ("ftheta", "kannala_brandt4", "equidistant", "fisheye")
DISTORTION_MODELS = ("none", *_POLYNOMIAL, *_FISHEYE)
"""Distortion model names sunkit recognises (lower case; RealSense's spellings are normalised)."""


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
        Optional ``{"model": str, "coeffs": [float, ...]}``. Only an identity distortion is
        accepted (model ``none``, or a Brown-Conrady model whose coefficients are all zero): sunkit
        does not undistort, so anything else raises :class:`~sunkit.errors.IntrinsicsError`.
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


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)


def normalize_distortion(model: object, coeffs: object, *, source: str = "distortion") -> dict:
    """The canonical ``{"model": name, "coeffs": [float, ...]}`` of a distortion, in any spelling.

    Parameters
    ----------
    model : str or int
        A name in :data:`DISTORTION_MODELS`, in RealSense's spellings too (``"Inverse Brown
        Conrady"``, ``"distortion.inverse_brown_conrady"``) or an ``rs2_distortion`` enum value
        (0 none, 1 modified Brown-Conrady, 2 inverse Brown-Conrady, 3 F-theta, 4 Brown-Conrady,
        5 Kannala-Brandt).
    coeffs : sequence of float
        The coefficients (RealSense: ``k1, k2, p1, p2, k3``); dimensionless.
    source : str, keyword-only
        Where the values come from, for messages (a file name).

    Returns
    -------
    dict
        ``{"model": str, "coeffs": list[float]}``; it is not checked for being the identity.

    Raises
    ------
    IntrinsicsError
        An unknown model, or coefficients that are not a list of finite numbers.
    """
    if isinstance(model, (int, np.integer)) and not isinstance(model, bool):
        if not 0 <= int(model) < len(_RS2_MODELS):
            raise IntrinsicsError(f"{source}: distortion model {model} is not an rs2_distortion value "
                                  f"(0..{len(_RS2_MODELS) - 1})")
        name = _RS2_MODELS[int(model)]
    elif isinstance(model, str):
        name = model.strip().lower().removeprefix("distortion.").replace(" ", "_").replace("-", "_")
    else:
        raise IntrinsicsError(f"{source}: distortion model must be a name or an rs2_distortion number, "
                              f"got {model!r}")
    if name not in DISTORTION_MODELS:
        raise IntrinsicsError(f"{source}: unknown distortion model {model!r}; expected one of "
                              f"{', '.join(DISTORTION_MODELS)}")
    if not isinstance(coeffs, (list, tuple, np.ndarray)) or not all(_is_number(c) for c in coeffs):
        raise IntrinsicsError(f"{source}: distortion coefficients must be a list of numbers, got {coeffs!r}")
    values = [float(c) for c in coeffs]
    if not all(math.isfinite(c) for c in values):
        raise IntrinsicsError(f"{source}: distortion coefficients must be finite, got {values}")
    return {"model": name, "coeffs": values}


def _check_distortion(d: object, *, source: str) -> None:
    if not isinstance(d, dict) or "model" not in d or "coeffs" not in d:
        raise IntrinsicsError(f"{source}: field 'distortion' must be {{'model': ..., 'coeffs': [...]}}, got {d!r}")
    canon = normalize_distortion(d["model"], d["coeffs"], source=source)
    name, coeffs = canon["model"], canon["coeffs"]
    if name in _FISHEYE:
        raise IntrinsicsError(
            f"{source}: distortion model {name!r} is a fisheye model; sunkit back-projects with the "
            "pinhole model and does not undistort: rectify the colour and depth images to a pinhole "
            "camera first and give model 'none'"
        )
    if name != "none" and any(c != 0.0 for c in coeffs):
        raise IntrinsicsError(
            f"{source}: distortion {name} with non-zero coefficients {coeffs} would be ignored: sunkit "
            "back-projects with the pinhole model and does not undistort; undistort the colour and depth "
            "images first and give zero coefficients (`sunkit import realsense` does this for a "
            "RealSense recording)"
        )


def _check(intr: Intrinsics, *, source: str) -> None:
    for name in ("width", "height"):
        v = getattr(intr, name)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
            raise IntrinsicsError(f"{source}: field '{name}' must be a positive integer, got {v!r}")
    for name in ("fx", "fy", "depth_scale"):
        v = getattr(intr, name)
        if not _is_number(v):
            raise IntrinsicsError(f"{source}: field '{name}' must be a number, got {v!r}")
        if not math.isfinite(v) or v <= 0:
            what = "focal length" if name in ("fx", "fy") else "depth scale"
            raise IntrinsicsError(f"{source}: field '{name}' ({what}) must be positive and finite, got {v!r}")
    for name in ("cx", "cy"):
        v = getattr(intr, name)
        if not _is_number(v) or not math.isfinite(v):
            raise IntrinsicsError(f"{source}: field '{name}' must be a finite number, got {v!r}")
    if intr.distortion is not None:
        _check_distortion(intr.distortion, source=source)


def _merge_realsense_names(raw: dict, path: Path) -> None:
    """Fold RealSense's ``ppx``/``ppy`` and top-level ``model``/``coeffs`` into the contract's keys."""
    for ours, theirs in (("cx", "ppx"), ("cy", "ppy")):
        if theirs in raw:
            if ours in raw and raw[ours] != raw[theirs]:
                raise IntrinsicsError(f"{path}: both '{ours}' ({raw[ours]!r}) and '{theirs}' ({raw[theirs]!r}) "
                                      "are given and differ; give one")
            raw[ours] = raw.pop(theirs)
    if "model" in raw or "coeffs" in raw:
        if "distortion" in raw:
            raise IntrinsicsError(f"{path}: give the distortion either as 'distortion' or as RealSense's "
                                  "'model' and 'coeffs', not both")
        if "model" not in raw or "coeffs" not in raw:
            given = "model" if "model" in raw else "coeffs"
            raise IntrinsicsError(f"{path}: RealSense intrinsics need both 'model' and 'coeffs', got only '{given}'")
        raw["distortion"] = normalize_distortion(raw.pop("model"), raw.pop("coeffs"), source=str(path))
    elif isinstance(raw.get("distortion"), dict) and {"model", "coeffs"} <= set(raw["distortion"]):
        d = raw["distortion"]
        raw["distortion"] = normalize_distortion(d["model"], d["coeffs"], source=str(path))


def read_intrinsics(path: str | Path, *, depth_scale: float | None = None) -> Intrinsics:
    """Read an intrinsics JSON: the contract's keys, or RealSense's ``rs2_intrinsics`` fields.

    Parameters
    ----------
    path : str or Path
        The JSON object: ``width, height`` (px), ``fx, fy`` (px), ``cx, cy`` or ``ppx, ppy`` (px),
        ``depth_scale`` (metres per depth unit), and optionally ``distortion: {model, coeffs}`` or
        RealSense's top-level ``model`` and ``coeffs``.
    depth_scale : float, optional, keyword-only
        Metres per depth unit, for a file that has no ``depth_scale`` key (RealSense keeps it on the
        depth sensor, not in ``rs2_intrinsics``). A file whose own value differs is an error.

    Returns
    -------
    Intrinsics
        With the distortion in canonical form (``{"model": name, "coeffs": [float, ...]}``).

    Raises
    ------
    DataFileError
        The file is missing or is not valid JSON.
    IntrinsicsError
        A key is missing, a value is impossible (non-positive focal length, ...), or the distortion is
        not the identity (sunkit does not undistort; see the module notes).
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
    _merge_realsense_names(raw, path)
    if depth_scale is not None:
        if "depth_scale" in raw and raw["depth_scale"] != depth_scale:
            raise IntrinsicsError(f"{path}: the file says depth_scale {raw['depth_scale']!r} but "
                                  f"{depth_scale!r} was given; give one")
        raw["depth_scale"] = depth_scale
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        hint = ("; the depth scale (metres per depth unit, 0.001 for most RealSense D4xx) can also be "
                "given separately: `sunkit import intrinsics FILE --depth-scale S`") if "depth_scale" in missing else ""
        raise IntrinsicsError(
            f"{path}: missing key(s) {', '.join(repr(k) for k in missing)}; "
            f"expected {', '.join(_REQUIRED)} (cx/cy may be given as ppx/ppy){hint}"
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
    """Write ``intrinsics`` as the contract's JSON (sorted keys, stable bytes).

    Parameters
    ----------
    path : str or Path
        The JSON file to write (overwritten).
    intrinsics : Intrinsics
        Written with the contract's key names (``cx``/``cy``, ``distortion`` only when set).
    """
    Path(path).write_text(json.dumps(intrinsics.to_dict(), indent=2, sort_keys=True) + "\n")
