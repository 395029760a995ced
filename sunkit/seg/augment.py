"""Training augmentations on an image and its instance masks.

A sample travels through the pipeline as ``(image, classes, masks)``: image (H, W, 3) uint8 RGB,
classes (n,) int64 and masks (n, H, W) bool at full image resolution, one mask per instance (all
fragments of one class of one capture already merged).  Carrying masks instead of polygons keeps
every geometric step exact: a mosaic tile crops its masks together with its pixels, and an affine
warp moves both with one matrix.  :func:`format_targets` turns the final masks into boxes and the
1/4-resolution overlap map the loss expects.

All randomness comes from an explicit ``rng: np.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from sunkit.seg.depth_channel import pad_values
from sunkit.seg.letterbox import letterbox_params

__all__ = [
    "AugmentConfig",
    "mosaic4",
    "letterbox_sample",
    "zoom_sample",
    "random_affine",
    "augment_hsv",
    "augment_photometric",
    "fliplr",
    "mask_box",
    "format_targets",
]

PAD_VALUE = 114


@dataclass(frozen=True)
class AugmentConfig:
    """Augmentation strengths (the reference defaults).

    Parameters
    ----------
    mosaic : float
        Probability of a 4-image mosaic (0 after close-mosaic).
    scale : float
        Random zoom factor drawn from ``U(1 - scale, 1 + scale)``.
    translate : float
        Random shift, a fraction of the output size, drawn from ``U(-translate, translate)``.
    hsv_h, hsv_s, hsv_v : float
        Hue, saturation and value jitter gains.
    fliplr : float
        Probability of a horizontal flip.
    zoom : float
        Probability of a head-centred zoom crop (:func:`zoom_sample`) instead of the mosaic or
        letterbox path: the training images of a two-pass (``zoom``) predictor, which looks at the
        whole image first and then at a square crop around the head.  0 (default) is the reference
        pipeline.
    zoom_min, zoom_max : float
        Side of the zoom crop as a multiple of the head box's long side, drawn from
        ``U(zoom_min, zoom_max)``; the predictor's crop margin lies inside this range.
    zoom_jitter : float
        Shift of the crop centre from the head box centre, a fraction of the crop side drawn from
        ``U(-zoom_jitter, zoom_jitter)`` on each axis.
    white_balance, blur, noise : float
        Photometric shifts beyond the HSV jitter (:func:`augment_photometric`): a colour cast, a
        defocus and sensor noise, for cameras and light that do not look like the generator's.
        All 0 (default) is the reference pipeline.
    """

    mosaic: float = 1.0
    scale: float = 0.5
    translate: float = 0.1
    hsv_h: float = 0.015
    hsv_s: float = 0.7
    hsv_v: float = 0.4
    fliplr: float = 0.5
    zoom: float = 0.0
    zoom_min: float = 1.05
    zoom_max: float = 1.9
    zoom_jitter: float = 0.1
    white_balance: float = 0.0
    blur: float = 0.0
    noise: float = 0.0


def mosaic4(
    tiles: list[tuple[np.ndarray, np.ndarray, np.ndarray]], imgsz: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Place four samples around a random centre of a ``2*imgsz`` square canvas.

    Parameters
    ----------
    tiles : list of 4 (image, classes, masks)
        Samples already resized so their long side is ``imgsz``.
    imgsz : int
        Output size of the training image in pixels; the canvas is twice that, filled with 114.
    rng : numpy.random.Generator
        Draws the mosaic centre uniformly from ``[imgsz/2, 3*imgsz/2]`` on each axis.

    Returns
    -------
    canvas : (2s, 2s, 3) uint8
    classes : (n,) int64
    masks : (n, 2s, 2s) bool
        Each tile's masks cropped with its pixels.
    """
    s = int(imgsz)
    xc, yc = (int(v) for v in rng.uniform(s / 2, 3 * s / 2, size=2))
    canvas = np.empty((2 * s, 2 * s, tiles[0][0].shape[2]), dtype=np.uint8)
    canvas[:] = pad_values(tiles[0][0], PAD_VALUE)
    all_cls, all_masks = [], []
    for i, (img, cls, masks) in enumerate(tiles):
        h, w = img.shape[:2]
        if i == 0:  # top left: its bottom-right corner at the centre
            x1a, y1a, x2a, y2a = max(xc - w, 0), max(yc - h, 0), xc, yc
            x1b, y1b, x2b, y2b = w - (x2a - x1a), h - (y2a - y1a), w, h
        elif i == 1:  # top right
            x1a, y1a, x2a, y2a = xc, max(yc - h, 0), min(xc + w, 2 * s), yc
            x1b, y1b, x2b, y2b = 0, h - (y2a - y1a), min(w, x2a - x1a), h
        elif i == 2:  # bottom left
            x1a, y1a, x2a, y2a = max(xc - w, 0), yc, xc, min(2 * s, yc + h)
            x1b, y1b, x2b, y2b = w - (x2a - x1a), 0, w, min(y2a - y1a, h)
        else:  # bottom right
            x1a, y1a, x2a, y2a = xc, yc, min(xc + w, 2 * s), min(2 * s, yc + h)
            x1b, y1b, x2b, y2b = 0, 0, min(w, x2a - x1a), min(y2a - y1a, h)
        canvas[y1a:y2a, x1a:x2a] = img[y1b:y2b, x1b:x2b]
        for c, m in zip(cls, masks, strict=True):
            big = np.zeros((2 * s, 2 * s), dtype=bool)
            big[y1a:y2a, x1a:x2a] = m[y1b:y2b, x1b:x2b]
            all_cls.append(int(c))
            all_masks.append(big)
    return _pack(canvas, all_cls, all_masks)


def _pack(img: np.ndarray, cls: list[int], masks: list[np.ndarray]):
    h, w = img.shape[:2]
    if masks:
        return img, np.asarray(cls, dtype=np.int64), np.stack(masks)
    return img, np.zeros(0, dtype=np.int64), np.zeros((0, h, w), dtype=bool)


def letterbox_sample(
    img: np.ndarray, classes: np.ndarray, masks: np.ndarray, imgsz: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Letterbox an image and its masks to ``imgsz x imgsz`` (centred, grey 114 padding).

    Parameters
    ----------
    img : (H, W, 3) uint8
    classes : (n,) int64
    masks : (n, H, W) bool
    imgsz : int

    Returns
    -------
    (imgsz, imgsz, 3) uint8, (n,) int64, (n, imgsz, imgsz) bool
    """
    (uh, uw), _, (top, bottom, left, right) = letterbox_params(img.shape[:2], (imgsz, imgsz))
    if (uh, uw) != img.shape[:2]:
        img = cv2.resize(img, (uw, uh), interpolation=cv2.INTER_LINEAR)
        masks = (
            np.stack([_resize_mask(m, uw, uh) for m in masks]) if len(masks) else np.zeros((0, uh, uw), bool)
        )
    img = cv2.copyMakeBorder(img, top, bottom, left, right, cv2.BORDER_CONSTANT, value=pad_values(img, PAD_VALUE))
    masks = np.pad(masks, ((0, 0), (top, bottom), (left, right)))
    return img, classes, masks


def zoom_sample(
    img: np.ndarray,
    classes: np.ndarray,
    polygons: list[list[np.ndarray]],
    imgsz: int,
    rng: np.random.Generator,
    *,
    margin: tuple[float, float] = (1.05, 1.9),
    jitter: float = 0.1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A square crop around all instances of a full-resolution image, resized to ``imgsz``.

    The crop is cut by :func:`sunkit.seg.letterbox.crop_square` (grey 114 outside the image) and
    resized like the letterbox (``INTER_LINEAR``), exactly as the two-pass predictor cuts its second
    pass; the masks are rasterised from the polygons directly at the output resolution (exact).

    Parameters
    ----------
    img : (H, W, 3) uint8
        Image at its original resolution.
    classes : (n,) int64
    polygons : list of n lists of (k, 2) float arrays
        Fragments of each instance in original pixel coordinates.
    imgsz : int
        Output side in pixels.
    rng : numpy.random.Generator
        Draws the crop side factor ``U(*margin)`` and the centre shift ``U(-jitter, jitter)`` (x, y).
    margin : (float, float)
        Range of the crop side as a multiple of the long side of the instances' union box.
    jitter : float
        Range of the centre shift as a fraction of the crop side.

    Returns
    -------
    (imgsz, imgsz, 3) uint8, (n,) int64, (n, imgsz, imgsz) bool
        With no instance the image is letterboxed instead.
    """
    from sunkit.io import rasterize_polygons
    from sunkit.seg.letterbox import crop_square

    pts = [p for frags in polygons for p in frags if len(p)]
    if not pts:
        h, w = img.shape[:2]
        return letterbox_sample(img, classes, np.zeros((len(classes), h, w), bool), imgsz)
    allp = np.concatenate(pts)
    (x0, y0), (x1, y1) = allp.min(0), allp.max(0)
    side = max(x1 - x0, y1 - y0, 8.0) * rng.uniform(*margin)
    cx = (x0 + x1) / 2 + rng.uniform(-jitter, jitter) * side
    cy = (y0 + y1) / 2 + rng.uniform(-jitter, jitter) * side
    crop, (ox, oy) = crop_square(img, (cx, cy), side)
    k = imgsz / crop.shape[0]
    out = cv2.resize(crop, (imgsz, imgsz), interpolation=cv2.INTER_LINEAR)
    masks = np.zeros((len(classes), imgsz, imgsz), dtype=bool)
    for i, frags in enumerate(polygons):
        if frags:
            masks[i] = rasterize_polygons([(p - [ox, oy]) * k for p in frags], imgsz, imgsz)
    return out, np.asarray(classes, dtype=np.int64), masks


def _resize_mask(m: np.ndarray, w: int, h: int) -> np.ndarray:
    return cv2.resize(m.astype(np.uint8) * 255, (w, h), interpolation=cv2.INTER_LINEAR) >= 128


def random_affine(
    img: np.ndarray,
    classes: np.ndarray,
    masks: np.ndarray,
    *,
    out_size: int,
    scale: float,
    translate: float,
    rng: np.random.Generator,
    min_box_px: float = 2.0,
    max_aspect: float = 100.0,
    min_area_ratio: float = 0.01,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random zoom and shift about the image centre, cropped to ``out_size`` (no rotation or shear).

    The centre of ``img`` is moved to the origin, scaled by ``U(1 - scale, 1 + scale)`` and moved to
    ``U(0.5 - translate, 0.5 + translate) * out_size``; the border is filled with 114.  For a
    ``2s`` mosaic canvas and ``out_size = s`` this is the reference's crop of the mosaic back to s.

    Instances are dropped when their box is at most ``min_box_px`` wide or tall, their aspect ratio
    exceeds ``max_aspect``, or less than ``min_area_ratio`` of their (scaled) area remains.

    Parameters
    ----------
    img : (H, W, 3) uint8
    classes : (n,) int64
    masks : (n, H, W) bool
    out_size : int
        Output side in pixels.
    scale, translate : float
        Augmentation strengths.
    rng : numpy.random.Generator

    Returns
    -------
    (out_size, out_size, 3) uint8, (m,) int64, (m, out_size, out_size) bool
    """
    h, w = img.shape[:2]
    s = rng.uniform(1 - scale, 1 + scale)
    tx, ty = rng.uniform(0.5 - translate, 0.5 + translate, size=2) * out_size
    mat = np.array([[s, 0.0, tx - s * w / 2], [0.0, s, ty - s * h / 2]], dtype=np.float64)
    out = cv2.warpAffine(
        img,
        mat,
        (out_size, out_size),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=pad_values(img, PAD_VALUE),
    )
    keep_cls, keep_masks = [], []
    for c, m in zip(classes, masks, strict=True):
        area0 = float(m.sum()) * s * s
        if area0 <= 0:
            continue
        wm = (
            cv2.warpAffine(
                m.astype(np.uint8) * 255,
                mat,
                (out_size, out_size),
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=0,
            )
            >= 128
        )
        box = mask_box(wm)
        if box is None:
            continue
        bw, bh = box[2] - box[0], box[3] - box[1]
        if bw <= min_box_px or bh <= min_box_px:
            continue
        if max(bw / bh, bh / bw) >= max_aspect or wm.sum() / area0 <= min_area_ratio:
            continue
        keep_cls.append(int(c))
        keep_masks.append(wm)
    return _pack(out, keep_cls, keep_masks)


def augment_hsv(
    img: np.ndarray, *, hgain: float, sgain: float, vgain: float, rng: np.random.Generator
) -> np.ndarray:
    """Random hue, saturation and value jitter of an RGB image (new array).

    Per image ``r ~ U(-1, 1) * gain`` for each channel; hue shifts by ``r_h * 180`` (mod 180, OpenCV's
    hue scale), saturation and value are multiplied by ``1 + r`` and clipped to [0, 255].

    Parameters
    ----------
    img : (H, W, 3) uint8 RGB

    Returns
    -------
    (H, W, 3) uint8 RGB
    """
    if not (hgain or sgain or vgain):
        return img
    r = rng.uniform(-1, 1, 3) * np.array([hgain, sgain, vgain])
    hue, sat, val = cv2.split(cv2.cvtColor(img, cv2.COLOR_RGB2HSV))
    x = np.arange(256, dtype=np.float64)
    lut_hue = np.mod(x + r[0] * 180, 180).astype(np.uint8)
    lut_sat = np.clip(x * (1 + r[1]), 0, 255).astype(np.uint8)
    lut_val = np.clip(x * (1 + r[2]), 0, 255).astype(np.uint8)
    hsv = cv2.merge((cv2.LUT(hue, lut_hue), cv2.LUT(sat, lut_sat), cv2.LUT(val, lut_val)))
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)


def augment_photometric(
    img: np.ndarray, *, white_balance: float, blur: float, noise: float, rng: np.random.Generator
) -> np.ndarray:
    """Random colour cast, defocus and sensor noise of an RGB image (the masks do not move).

    - colour cast: the red and blue channels are multiplied by ``exp(+-w)`` and ``exp(-+w)`` with
      ``w ~ U(0, white_balance)`` (a warmer or colder light than the generator's);
    - defocus: with probability ``blur``, a Gaussian blur of sigma ``U(0.3, 1.5)`` pixels;
    - noise: additive Gaussian noise of sigma ``U(0, noise)`` grey levels.

    Parameters
    ----------
    img : (H, W, 3) uint8 RGB
    white_balance : float
        Largest log gain of the colour cast (0: none).
    blur : float
        Probability of the blur, in [0, 1].
    noise : float
        Largest noise sigma, 8-bit grey levels (0: none).
    rng : numpy Generator

    Returns
    -------
    (H, W, 3) uint8 RGB
        A new array; ``img`` itself when all three are 0 (no random numbers are drawn then).
    """
    if not (white_balance or blur or noise):
        return img
    f = img.astype(np.float32)
    if white_balance:
        w = rng.uniform(0.0, white_balance) * (1.0 if rng.random() < 0.5 else -1.0)
        f = f * np.array([np.exp(w), 1.0, np.exp(-w)], np.float32)
    if blur and rng.random() < blur:
        f = cv2.GaussianBlur(f, (0, 0), float(rng.uniform(0.3, 1.5)))
    if noise:
        f = f + rng.normal(0.0, rng.uniform(0.0, noise), f.shape).astype(np.float32)
    return np.clip(np.round(f), 0, 255).astype(np.uint8)


def fliplr(img: np.ndarray, masks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mirror an image (H, W, 3) and its masks (n, H, W) left to right (new arrays)."""
    return np.ascontiguousarray(img[:, ::-1]), np.ascontiguousarray(masks[:, :, ::-1])


def mask_box(mask: np.ndarray) -> np.ndarray | None:
    """Tight xyxy box (pixel edges) of a (H, W) bool mask, float64 (4,); None when empty."""
    cols = np.flatnonzero(mask.any(0))
    if cols.size == 0:
        return None
    rows = np.flatnonzero(mask.any(1))
    return np.array([cols[0], rows[0], cols[-1] + 1, rows[-1] + 1], dtype=np.float64)


def format_targets(
    img: np.ndarray, classes: np.ndarray, masks: np.ndarray, *, mask_ratio: int = 4
) -> dict[str, np.ndarray]:
    """Boxes and the 1/4-resolution overlap map of a final training image.

    Instances are sorted by descending mask area and painted in that order, so a smaller instance
    sits on top of a larger one; the returned classes and boxes follow the same order, and value
    ``k`` of the map marks the ``k``-th returned instance.

    Parameters
    ----------
    img : (H, W, 3) uint8
    classes : (n,) int64
    masks : (n, H, W) bool
    mask_ratio : int
        Downsampling of the overlap map.

    Returns
    -------
    dict
        ``img`` (3, H, W) uint8 CHW; ``cls`` (m,) int64; ``bboxes`` (m, 4) float32 normalised xywh;
        ``masks`` (H/ratio, W/ratio) uint8 overlap map.
    """
    h, w = img.shape[:2]
    mh, mw = h // mask_ratio, w // mask_ratio
    boxes, keep = [], []
    for i, m in enumerate(masks):
        b = mask_box(m)
        if b is not None:
            boxes.append(b)
            keep.append(i)
    overlap = np.zeros((mh, mw), dtype=np.uint8)
    if keep:
        areas = np.array([masks[i].sum() for i in keep])
        order = np.argsort(-areas, kind="stable")
        keep = [keep[j] for j in order]
        boxes = np.stack([boxes[j] for j in order])
        for k, i in enumerate(keep, start=1):
            small = cv2.resize(masks[i].astype(np.float32), (mw, mh), interpolation=cv2.INTER_AREA) >= 0.5
            overlap[small] = k
        xywh = np.stack(
            [
                (boxes[:, 0] + boxes[:, 2]) / 2 / w,
                (boxes[:, 1] + boxes[:, 3]) / 2 / h,
                (boxes[:, 2] - boxes[:, 0]) / w,
                (boxes[:, 3] - boxes[:, 1]) / h,
            ],
            1,
        )
        cls = classes[keep].astype(np.int64)
    else:
        xywh = np.zeros((0, 4))
        cls = np.zeros(0, dtype=np.int64)
    return {
        "img": np.ascontiguousarray(img.transpose(2, 0, 1)),
        "cls": cls,
        "bboxes": xywh.astype(np.float32),
        "masks": overlap,
    }
