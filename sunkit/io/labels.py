"""YOLO segmentation labels: read, write, rasterise, polygons from masks, fragment merging.

A label file holds one instance per line, ``class x1 y1 x2 y2 ...`` with coordinates normalised to
[0, 1] by image width and height. A line with an odd number of values after the class carries a
confidence as its last value (predictions). Several lines of one class are fragments of one region.

Coordinate convention: a normalised x maps to the continuous pixel coordinate ``x * W`` where pixel
``i`` spans ``[i, i + 1)`` (its centre is at ``i + 0.5``).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from sunkit.errors import DataFileError, LabelError

__all__ = [
    "LabelInstance",
    "read_labels",
    "write_labels",
    "format_labels",
    "rasterize_labels",
    "rasterize_polygons",
    "polygons_from_mask",
    "merge_fragments",
    "CLASS_NAMES",
    "mask_outlines_px",
    "outline_masks",
]

CLASS_NAMES = ("disc_surface", "disc_edge")
_EPS = 1e-6  # tolerance for coordinates written as 1.0000001 by float formatting


@dataclass(frozen=True, eq=False)
class LabelInstance:
    """One polygon of one class.

    Parameters
    ----------
    cls : int
        Class index (0 = disc_surface, 1 = disc_edge).
    polygon : (K, 2) float64
        Vertices ``(x, y)`` normalised to [0, 1] by image width and height, K >= 3.
    conf : float or None
        Detection confidence for predictions; None for ground truth.
    """

    cls: int
    polygon: np.ndarray = field(repr=False)
    conf: float | None = None

    def pixels(self, height: int, width: int) -> np.ndarray:
        """Vertices in continuous pixel coordinates, (K, 2) float64."""
        return self.polygon * np.array([width, height], dtype=np.float64)


def _parse_line(line: str, *, where: str, num_classes: int | None) -> LabelInstance:
    tokens = line.split()
    try:
        cls_f = float(tokens[0])
    except ValueError:
        raise LabelError(f"{where}: class must be an integer, got {tokens[0]!r}") from None
    if not cls_f.is_integer() or cls_f < 0:
        raise LabelError(f"{where}: class must be a non-negative integer, got {tokens[0]!r}")
    cls = int(cls_f)
    if num_classes is not None and cls >= num_classes:
        raise LabelError(f"{where}: class {cls} out of range; expected 0..{num_classes - 1}")
    try:
        values = np.array([float(t) for t in tokens[1:]], dtype=np.float64)
    except ValueError as e:
        raise LabelError(f"{where}: coordinates must be numbers ({e})") from None
    conf = None
    if len(values) % 2 == 1:
        conf = float(values[-1])
        values = values[:-1]
        if not (0.0 <= conf <= 1.0):
            raise LabelError(f"{where}: confidence must be in [0, 1], got {conf}")
    if len(values) < 6:
        raise LabelError(f"{where}: a polygon needs at least 3 points (6 values), got {len(values)} values")
    if not np.all(np.isfinite(values)):
        raise LabelError(f"{where}: coordinates must be finite")
    if values.min() < -_EPS or values.max() > 1 + _EPS:
        bad = values[(values < -_EPS) | (values > 1 + _EPS)][0]
        raise LabelError(f"{where}: coordinate {bad:g} outside [0, 1] (coordinates are normalised)")
    return LabelInstance(cls, np.clip(values, 0.0, 1.0).reshape(-1, 2), conf)


def read_labels(path: str | Path, *, num_classes: int | None = None) -> list[LabelInstance]:
    """Read a YOLO-seg label file (ground truth or predictions with confidence).

    An empty file gives an empty list. Raises :class:`DataFileError` when the file is missing and
    :class:`LabelError` naming the file and line for a malformed line.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DataFileError(f"{path}: label file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise DataFileError(f"{path}: unreadable label file ({e})") from None
    out = []
    for i, line in enumerate(text.splitlines(), start=1):
        if line.strip():
            out.append(_parse_line(line, where=f"{path}, line {i}", num_classes=num_classes))
    return out


def format_labels(instances: list[LabelInstance]) -> str:
    """The text of a label file: fixed 6-decimal coordinates, confidence appended when present."""
    lines = []
    for inst in instances:
        coords = " ".join(f"{v:.6f}" for v in np.asarray(inst.polygon, dtype=np.float64).ravel())
        line = f"{int(inst.cls)} {coords}"
        if inst.conf is not None:
            line += f" {inst.conf:.5f}"
        lines.append(line)
    return "".join(line + "\n" for line in lines)


def write_labels(path: str | Path, instances: list[LabelInstance]) -> None:
    """Write a YOLO-seg label file (an empty list writes an empty file)."""
    Path(path).write_text(format_labels(instances))


def _scanline_fill(poly: np.ndarray, height: int, width: int, acc: np.ndarray) -> None:
    """Even-odd scanline fill of one polygon into ``acc`` ((H, W+1) int32 difference array).

    A pixel ``(r, c)`` is inside when its centre ``(c + 0.5, r + 0.5)`` is inside the polygon
    (half-open rule on both axes, so shared edges between fragments are neither lost nor doubled).
    """
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    keep = y0 != y1
    x0, y0, x1, y1 = x0[keep], y0[keep], x1[keep], y1[keep]
    if len(x0) == 0:
        return
    ylo, yhi = np.minimum(y0, y1), np.maximum(y0, y1)
    # rows r with ylo <= r + 0.5 < yhi
    r_start = np.clip(np.ceil(ylo - 0.5).astype(np.int64), 0, height)
    r_end = np.clip(np.ceil(yhi - 0.5).astype(np.int64), 0, height)
    counts = np.maximum(r_end - r_start, 0)
    if counts.sum() == 0:
        return
    edge = np.repeat(np.arange(len(x0)), counts)
    offs = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    rows = r_start[edge] + offs
    yc = rows + 0.5
    t = (yc - y0[edge]) / (y1[edge] - y0[edge])
    xs = x0[edge] + t * (x1[edge] - x0[edge])
    order = np.lexsort((xs, rows))
    rows, xs = rows[order], xs[order]
    # crossings come in pairs per row (closed polygon, half-open rule)
    a, b = xs[0::2], xs[1::2]
    r = rows[0::2]
    c0 = np.clip(np.ceil(a - 0.5).astype(np.int64), 0, width)
    c1 = np.clip(np.ceil(b - 0.5).astype(np.int64), 0, width)
    good = c1 > c0
    np.add.at(acc, (r[good], c0[good]), 1)
    np.add.at(acc, (r[good], c1[good]), -1)


def rasterize_polygons(polygons_px: list[np.ndarray], height: int, width: int) -> np.ndarray:
    """Fill polygons given in continuous pixel coordinates into one (H, W) bool mask.

    A pixel is inside when its centre is inside a polygon (exact sub-pixel test; several polygons
    are united). Pixel ``i`` spans ``[i, i + 1)``.
    """
    mask = np.zeros((height, width), dtype=bool)
    for p in polygons_px:
        p = np.asarray(p, dtype=np.float64)
        if len(p) < 3 or not np.all(np.isfinite(p)):
            continue
        # work inside the polygon's bounding box only (pixel centres strictly inside it)
        r0 = int(np.clip(np.floor(p[:, 1].min()), 0, height))
        r1 = int(np.clip(np.ceil(p[:, 1].max()) + 1, 0, height))
        c0 = int(np.clip(np.floor(p[:, 0].min()), 0, width))
        c1 = int(np.clip(np.ceil(p[:, 0].max()) + 1, 0, width))
        if r1 <= r0 or c1 <= c0:
            continue
        h, w = r1 - r0, c1 - c0
        acc = np.zeros((h, w + 1), dtype=np.int32)
        _scanline_fill(p - np.array([c0, r0], dtype=np.float64), h, w, acc)
        mask[r0:r1, c0:c1] |= np.cumsum(acc[:, :w], axis=1) > 0
    return mask


def rasterize_labels(
    instances: list[LabelInstance], height: int, width: int, *, num_classes: int = 2
) -> np.ndarray:
    """Masks per class, all fragments of a class merged: (num_classes, H, W) bool."""
    if height <= 0 or width <= 0:
        raise LabelError(f"image size must be positive, got {width}x{height}")
    masks = np.zeros((num_classes, height, width), dtype=bool)
    for cls, insts in merge_fragments(instances).items():
        if cls >= num_classes:
            raise LabelError(f"class {cls} out of range; expected 0..{num_classes - 1}")
        masks[cls] = rasterize_polygons([i.pixels(height, width) for i in insts], height, width)
    return masks


def polygons_from_mask(
    mask: np.ndarray, *, min_area_px: float = 4.0, upsample: int = 4, tolerance_px: float = 0.35
) -> list[np.ndarray]:
    """Outer polygons of a binary mask, normalised to [0, 1].

    Parameters
    ----------
    mask : (H, W) bool
        Region mask.
    min_area_px : float
        Fragments smaller than this area (pixels) are dropped.
    upsample : int
        The mask is traced at ``upsample`` x resolution, so the polygon follows pixel edges to within
        ``0.5 / upsample`` px instead of running through boundary pixel centres (0.5 px inside).
    tolerance_px : float
        Douglas-Peucker simplification tolerance in original pixels.

    Returns
    -------
    list of (K, 2) float64
        One polygon per connected fragment (holes are not represented), largest first.
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2:
        raise LabelError(f"mask must be (H, W), got shape {mask.shape}")
    h, w = mask.shape
    if not mask.any():
        return []
    k = max(int(upsample), 1)
    m = mask.astype(np.uint8)
    if k > 1:
        m = cv2.resize(m, (w * k, h * k), interpolation=cv2.INTER_NEAREST)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    polys = []
    for c in contours:
        c = cv2.approxPolyDP(c, tolerance_px * k, True).reshape(-1, 2).astype(np.float64)
        pts = (c + 0.5) / k  # upsampled pixel centre -> continuous original pixel coordinates
        if len(pts) < 3:
            continue
        area = 0.5 * abs(float(np.dot(pts[:, 0], np.roll(pts[:, 1], 1)) - np.dot(pts[:, 1], np.roll(pts[:, 0], 1))))
        if area < min_area_px or math.isnan(area):
            continue
        polys.append((area, pts / np.array([w, h], dtype=np.float64)))
    polys.sort(key=lambda t: -t[0])
    return [np.clip(p, 0.0, 1.0) for _, p in polys]


def mask_outlines_px(masks: np.ndarray) -> dict[str, list]:
    """Each class mask's outer outlines as pixel polygons (holes left out), to draw them later.

    Parameters
    ----------
    masks : (2, H, W) bool
        Disc-surface and disc-edge masks (:data:`CLASS_NAMES` order).

    Returns
    -------
    dict
        ``{"disc_surface": [...], "disc_edge": [...]}``: per class, polygons as lists of ``[x, y]``
        pixel coordinates (0.1 px), largest first, simplified to half a pixel.
    """
    out = {}
    for name, m in zip(CLASS_NAMES, np.asarray(masks, dtype=bool), strict=True):
        rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
        if not len(rows):
            out[name] = []
            continue
        # traced inside the mask's box (one pixel of margin): the cost follows the head, not the image
        r0, c0 = max(rows[0] - 1, 0), max(cols[0] - 1, 0)
        crop = m[r0:rows[-1] + 2, c0:cols[-1] + 2]
        scale = np.array(crop.shape[::-1], dtype=np.float64)
        out[name] = [np.round(p * scale + (c0, r0), 1).tolist()
                     for p in polygons_from_mask(crop, upsample=2, tolerance_px=0.5)]
    return out


def outline_masks(outlines: dict, height: int, width: int) -> np.ndarray:
    """The class masks of :func:`mask_outlines_px`'s polygons: (2, H, W) bool (holes filled)."""
    return np.stack([rasterize_polygons([np.asarray(p, dtype=np.float64) for p in outlines.get(name) or []],
                                        height, width) for name in CLASS_NAMES])


def merge_fragments(instances: list[LabelInstance]) -> dict[int, list[LabelInstance]]:
    """Group the fragments of each class: ``{cls: [instances...]}`` in class order."""
    groups: dict[int, list[LabelInstance]] = defaultdict(list)
    for inst in instances:
        groups[int(inst.cls)].append(inst)
    return dict(sorted(groups.items()))
