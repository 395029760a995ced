"""Letterbox resizing and the exact mapping between original and letterboxed pixel coordinates.

The letterbox keeps the aspect ratio, resizes with bilinear interpolation and pads the two sides
of the short axis with a constant grey (114), as the reference inference does.  The padding actually
applied on the left/top is returned, so that

    x_letterbox = x_original * ratio_w + pad_w
    y_letterbox = y_original * ratio_h + pad_h

holds exactly for every pixel coordinate (in pixel-edge coordinates: 0 is the left edge of the first
pixel, W is the right edge of the last).  ``ratio_w`` and ``ratio_h`` are the per-axis scales really
applied (resized width / original width), which differ from the nominal gain only by rounding of the
resized size.

This module needs only numpy and OpenCV (no torch), so the data pipeline can use it in workers.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from sunkit.errors import ValidationError

__all__ = [
    "letterbox",
    "letterbox_params",
    "scale_boxes",
    "boxes_to_letterbox",
    "points_to_letterbox",
    "points_from_letterbox",
    "content_window",
    "crop_square",
]


def _as_hw(new_shape: int | tuple[int, int]) -> tuple[int, int]:
    if isinstance(new_shape, int | np.integer):
        return int(new_shape), int(new_shape)
    if len(new_shape) != 2:
        raise ValidationError(f"new_shape: expected an int or (h, w), got {new_shape!r}")
    return int(new_shape[0]), int(new_shape[1])


def letterbox_params(
    shape: tuple[int, int],
    new_shape: int | tuple[int, int] = (640, 640),
    *,
    auto: bool = False,
    scaleup: bool = True,
    stride: int = 32,
) -> tuple[tuple[int, int], tuple[float, float], tuple[int, int, int, int]]:
    """Compute the letterbox geometry for an image of ``shape`` without touching pixels.

    Parameters
    ----------
    shape : (h, w)
        Original image size in pixels.
    new_shape : int or (h, w)
        Target canvas size in pixels (with ``auto`` the canvas shrinks to the next multiple of ``stride``).
    auto : bool
        Pad only up to the next multiple of ``stride`` instead of the full ``new_shape``.
    scaleup : bool
        Allow the gain to exceed 1 (when False, small images are only padded).
    stride : int
        Stride for ``auto`` padding.

    Returns
    -------
    resized : (h, w)
        Size of the resized image content, in pixels.
    ratio : (ratio_w, ratio_h)
        Per-axis scale really applied (resized / original).
    pads : (top, bottom, left, right)
        Padding in pixels on each side.
    """
    h0, w0 = int(shape[0]), int(shape[1])
    if h0 <= 0 or w0 <= 0:
        raise ValidationError(f"image shape: expected positive (h, w), got {shape!r}")
    nh, nw = _as_hw(new_shape)
    if nh <= 0 or nw <= 0:
        raise ValidationError(f"new_shape: expected positive (h, w), got {new_shape!r}")
    r = min(nh / h0, nw / w0)
    if not scaleup:
        r = min(r, 1.0)
    uw, uh = int(round(w0 * r)), int(round(h0 * r))
    uw, uh = max(1, min(uw, nw)), max(1, min(uh, nh))
    dw, dh = nw - uw, nh - uh
    if auto:
        dw, dh = dw % stride, dh % stride
    dw, dh = dw / 2.0, dh / 2.0
    top, bottom = int(round(dh - 0.1)), int(round(dh + 0.1))
    left, right = int(round(dw - 0.1)), int(round(dw + 0.1))
    return (uh, uw), (uw / w0, uh / h0), (top, bottom, left, right)


def letterbox(
    image: np.ndarray,
    new_shape: int | tuple[int, int] = (640, 640),
    *,
    auto: bool = False,
    scaleup: bool = True,
    stride: int = 32,
    color: int | tuple[int, int, int] = 114,
) -> tuple[np.ndarray, tuple[float, float], tuple[float, float]]:
    """Resize ``image`` keeping its aspect ratio and pad it to ``new_shape``.

    Parameters
    ----------
    image : (H, W, 3) uint8 or (H, W) array
        Image to letterbox (channel order is kept; sunkit images are RGB).
    new_shape : int or (h, w)
        Target canvas size in pixels.
    auto : bool
        Pad only to the next multiple of ``stride`` (rectangular inference).
    scaleup : bool
        Allow enlarging the image; when False the gain is at most 1.
    stride : int
        Stride for ``auto``.
    color : int or (r, g, b)
        Padding value.

    Returns
    -------
    img : (h, w, 3) uint8
        Letterboxed image (``h, w == new_shape`` unless ``auto``).
    ratio : (ratio_w, ratio_h)
        Per-axis scale applied to the content (resized size / original size).
    pad : (pad_w, pad_h)
        Padding in pixels added on the left and on the top (integers stored as float), so
        ``x_lb = x * ratio_w + pad_w`` and ``y_lb = y * ratio_h + pad_h``.
    """
    image = np.asarray(image)
    if image.ndim not in (2, 3):
        raise ValidationError(f"image: expected (H, W, 3) or (H, W), got shape {image.shape}")
    (uh, uw), ratio, (top, bottom, left, right) = letterbox_params(
        image.shape[:2], new_shape, auto=auto, scaleup=scaleup, stride=stride
    )
    if (uh, uw) != image.shape[:2]:
        image = cv2.resize(image, (uw, uh), interpolation=cv2.INTER_LINEAR)
    if image.ndim == 3:
        value = (color,) * image.shape[2] if isinstance(color, int | np.integer) else tuple(color)
    else:
        value = color if isinstance(color, int | np.integer) else color[0]
    out = cv2.copyMakeBorder(image, top, bottom, left, right, cv2.BORDER_CONSTANT, value=value)
    return out, ratio, (float(left), float(top))


def crop_square(
    image: np.ndarray, center_xy: tuple[float, float], side_px: float, *, color: int = 114
) -> tuple[np.ndarray, tuple[int, int]]:
    """Cut a square of ``round(side_px)`` pixels centred near ``center_xy``; outside the image is ``color``.

    Parameters
    ----------
    image : (H, W, 3) uint8
    center_xy : (float, float)
        Crop centre in image pixels (x right, y down).
    side_px : float
        Crop side in pixels (at least 1).
    color : int
        Fill value where the square leaves the image.

    Returns
    -------
    crop : (S, S, 3) uint8
        ``S = max(1, round(side_px))``.
    origin : (int, int)
        Image coordinates ``(x0, y0)`` of the crop's top-left pixel edge: crop pixel ``(u, v)`` is image
        pixel ``(u + x0, v + y0)``.
    """
    image = np.asarray(image)
    side = max(1, int(round(float(side_px))))
    x0 = int(round(center_xy[0] - side / 2))
    y0 = int(round(center_xy[1] - side / 2))
    h, w = image.shape[:2]
    out = np.full((side, side, *image.shape[2:]), color, dtype=image.dtype)
    sx0, sy0, sx1, sy1 = max(x0, 0), max(y0, 0), min(x0 + side, w), min(y0 + side, h)
    if sx1 > sx0 and sy1 > sy0:
        out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = image[sy0:sy1, sx0:sx1]
    return out, (x0, y0)


def _check_boxes(boxes: np.ndarray, name: str = "boxes") -> np.ndarray:
    b = np.asarray(boxes, dtype=np.float64)
    if b.ndim != 2 or b.shape[1] < 4:
        raise ValidationError(f"{name}: expected (N, 4) xyxy, got shape {b.shape}")
    return b


def scale_boxes(
    boxes,
    ratio: tuple[float, float],
    pad: tuple[float, float],
    orig_shape: tuple[int, int],
    *,
    clip: bool = True,
):
    """Map xyxy boxes from letterboxed pixels back to the original image.

    Parameters
    ----------
    boxes : (N, 4) array or torch.Tensor
        Boxes ``x1, y1, x2, y2`` in letterboxed pixels (extra columns are left untouched).
    ratio, pad
        As returned by :func:`letterbox`.
    orig_shape : (H, W)
        Original image size; boxes are clipped to ``[0, W] x [0, H]`` when ``clip``.

    Returns
    -------
    (N, 4) same type as ``boxes`` (a new array / tensor), in original pixels.
    """
    rw, rh = ratio
    pw, ph = pad
    out = boxes.clone() if hasattr(boxes, "clone") else _check_boxes(boxes).copy()
    out[:, [0, 2]] = (out[:, [0, 2]] - pw) / rw
    out[:, [1, 3]] = (out[:, [1, 3]] - ph) / rh
    if clip:
        h, w = orig_shape
        out[:, [0, 2]] = out[:, [0, 2]].clip(0, w)
        out[:, [1, 3]] = out[:, [1, 3]].clip(0, h)
    return out


def boxes_to_letterbox(boxes, ratio: tuple[float, float], pad: tuple[float, float]):
    """Map xyxy boxes from original pixels into letterboxed pixels (inverse of :func:`scale_boxes`).

    Parameters
    ----------
    boxes : (N, 4) array or torch.Tensor
        Boxes in original pixels.
    ratio, pad
        As returned by :func:`letterbox`.

    Returns
    -------
    (N, 4) boxes in letterboxed pixels, same type as the input.
    """
    rw, rh = ratio
    pw, ph = pad
    out = boxes.clone() if hasattr(boxes, "clone") else _check_boxes(boxes).copy()
    out[:, [0, 2]] = out[:, [0, 2]] * rw + pw
    out[:, [1, 3]] = out[:, [1, 3]] * rh + ph
    return out


def points_to_letterbox(
    points: np.ndarray, ratio: tuple[float, float], pad: tuple[float, float]
) -> np.ndarray:
    """Map (K, 2) xy points from original pixels to letterboxed pixels.

    Parameters
    ----------
    points : (K, 2) float
        Pixel-edge coordinates in the original image.
    ratio, pad
        As returned by :func:`letterbox`.

    Returns
    -------
    (K, 2) float64 letterboxed pixel coordinates.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return np.stack([p[:, 0] * ratio[0] + pad[0], p[:, 1] * ratio[1] + pad[1]], axis=1)


def points_from_letterbox(
    points: np.ndarray, ratio: tuple[float, float], pad: tuple[float, float]
) -> np.ndarray:
    """Map (K, 2) xy points from letterboxed pixels back to original pixels (exact inverse).

    Parameters
    ----------
    points : (K, 2) float
        Letterboxed pixel coordinates.
    ratio, pad
        As returned by :func:`letterbox`.

    Returns
    -------
    (K, 2) float64 original pixel coordinates.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return np.stack([(p[:, 0] - pad[0]) / ratio[0], (p[:, 1] - pad[1]) / ratio[1]], axis=1)


def content_window(
    ratio: tuple[float, float], pad: tuple[float, float], orig_shape: tuple[int, int], *, scale: float = 1.0
) -> tuple[int, int, int, int]:
    """Integer window ``(top, left, bottom, right)`` of the image content inside a letterboxed map.

    Parameters
    ----------
    ratio, pad
        As returned by :func:`letterbox`.
    orig_shape : (H, W)
        Original image size.
    scale : float
        Scale of the map relative to the letterboxed image (0.25 for the 1/4-resolution prototypes).

    Returns
    -------
    (top, left, bottom, right) int
        Slice bounds, ``map[top:bottom, left:right]`` holds the content.
    """
    h, w = orig_shape
    top = pad[1] * scale
    left = pad[0] * scale
    bottom = (pad[1] + h * ratio[1]) * scale
    right = (pad[0] + w * ratio[0]) * scale
    t, lft = int(math.floor(top + 1e-6)), int(math.floor(left + 1e-6))
    b, r = int(math.ceil(bottom - 1e-6)), int(math.ceil(right - 1e-6))
    return t, lft, max(b, t + 1), max(r, lft + 1)
