"""Quality-control pictures of a capture: mask outlines and the measured geometry on the colour image.

numpy, OpenCV and Pillow only (no plotting library), so a batch command can write overlays
without loading plotly. Images are ``(H, W, 3) uint8`` RGB; masks ``(C, H, W) bool`` (class 0
``disc_surface``, 1 ``disc_edge``); points ``(N, 3) float64`` mm in the camera frame (x right,
y down, z forward), projected with the capture's pinhole intrinsics (pixel centres at integer
coordinates, as OpenCV draws).

Colours: the disc surface is outlined in cyan, the disc edge in magenta (drawn last, on top), each
with a dark halo so that it shows on petals, florets and sky alike; the measured outline points
are green where they lie on the fitted model and orange where they do not; the fitted ellipse
(front) or the band's boundary planes (side) are white.
"""

from __future__ import annotations

import io
import logging
import os
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from sunkit.errors import SunkitError, ValidationError
from sunkit.io import rasterize_labels, read_color, read_labels, read_samples

__all__ = [
    "MASK_COLORS",
    "FIT_COLOR",
    "ON_MODEL_COLOR",
    "OFF_MODEL_COLOR",
    "overlay_masks",
    "project_points",
    "draw_geometry",
    "draw_legend",
    "qc_thumbnail",
    "png_bytes",
    "write_overlay",
    "write_overlays",
]

logger = logging.getLogger(__name__)

#: RGB per class: 0 disc_surface (cyan), 1 disc_edge (magenta), then extras
MASK_COLORS = ((0, 200, 255), (255, 0, 200), (255, 220, 0), (0, 220, 90))
FIT_COLOR = (255, 255, 255)  # the fitted ellipse / band planes
ON_MODEL_COLOR = (0, 230, 118)  # outline points on the fitted model
OFF_MODEL_COLOR = (255, 145, 0)  # outline points off it (occlusion dents, petals)
_HALO = (20, 20, 20)
_CLASS_NAMES = ("disc_surface", "disc_edge")
_SHIFT = 2  # sub-pixel drawing: coordinates in quarter pixels


def _image(color) -> np.ndarray:
    img = np.asarray(color)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValidationError(f"color: expected an (H, W, 3) uint8 image, got shape {img.shape} dtype {img.dtype}")
    return img


def _masks(masks, shape: tuple[int, int]) -> np.ndarray:
    mk = np.asarray(masks, dtype=bool)
    if mk.ndim == 2:
        mk = mk[None]
    if mk.ndim != 3 or mk.shape[1:] != shape:
        raise ValidationError(f"masks: expected (C, {shape[0]}, {shape[1]}) bool, got shape {mk.shape}")
    return mk


def _auto_thickness(shape: tuple[int, int]) -> int:
    return max(1, int(round(max(shape) / 320)))


def overlay_masks(
    color,
    masks,
    *,
    thickness_px: int | None = None,
    fill_alpha: float = 0.0,
    colors: Sequence[Sequence[int]] = MASK_COLORS,
    halo: bool = True,
) -> np.ndarray:
    """Outline class masks on a colour image (the image stays visible inside them).

    Parameters
    ----------
    color : array_like, shape (H, W, 3), uint8
        RGB image.
    masks : array_like, shape (C, H, W) or (H, W), bool
        One mask per class (class 0 disc_surface, 1 disc_edge); later classes are drawn on top.
    thickness_px : int, optional, keyword-only
        Outline width in pixels; default one pixel per 320 pixels of the image's longer side, at
        most one per 80 pixels of the masks' extent (at least 1).
    fill_alpha : float in [0, 1], keyword-only
        Opacity of a tint of each mask in its colour (0, the default: outlines only).
    colors : sequence of RGB triples, keyword-only
        Colour per class (cycled).
    halo : bool, keyword-only
        Draw a dark line two pixels wider under each outline, so that it shows on any background.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        A copy of ``color`` with the outlines (outer boundaries and holes) drawn in.
    """
    img = _image(color)
    mk = _masks(masks, img.shape[:2])
    if not 0.0 <= fill_alpha <= 1.0:
        raise ValidationError(f"fill_alpha: expected a value in [0, 1], got {fill_alpha}")
    if thickness_px is None:  # by the image size, but thin enough not to bury a small head
        t = _auto_thickness(img.shape[:2])
        if mk.any():
            rows, cols = np.flatnonzero(mk.any(axis=(0, 2))), np.flatnonzero(mk.any(axis=(0, 1)))
            t = max(1, min(t, int(round(max(rows[-1] - rows[0], cols[-1] - cols[0]) / 80))))
    else:
        t = int(thickness_px)
    if t < 1:
        raise ValidationError(f"thickness_px: expected >= 1, got {thickness_px}")
    out = img.copy()
    if fill_alpha > 0:
        blend = out.astype(np.float64)
        for k in range(mk.shape[0]):
            blend[mk[k]] = (1 - fill_alpha) * blend[mk[k]] + fill_alpha * np.asarray(colors[k % len(colors)], float)
        out = np.clip(np.round(blend), 0, 255).astype(np.uint8)
    for k in range(mk.shape[0]):
        if not mk[k].any():
            continue
        contours, _ = cv2.findContours(mk[k].astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
        if halo:
            cv2.drawContours(out, contours, -1, _HALO, t + 2, lineType=cv2.LINE_8)
        cv2.drawContours(out, contours, -1, tuple(int(c) for c in colors[k % len(colors)]), t, lineType=cv2.LINE_8)
    return out


def project_points(points_mm, intrinsics) -> np.ndarray:
    """Pinhole projection of camera-frame points into the image.

    Parameters
    ----------
    points_mm : array_like, shape (N, 3), float (mm)
        Camera frame (x right, y down, z forward).
    intrinsics : sunkit.io.Intrinsics
        ``fx, fy, cx, cy`` in pixels.

    Returns
    -------
    ndarray, shape (N, 2), float64
        ``(u, v)`` pixel coordinates (column, row; pixel centres at integers); NaN for a point
        at or behind the camera (z <= 0).
    """
    p = np.asarray(points_mm, dtype=np.float64).reshape(-1, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(p[:, 2] > 0, p[:, 2], np.nan)
        u = intrinsics.fx * p[:, 0] / z + intrinsics.cx
        v = intrinsics.fy * p[:, 1] / z + intrinsics.cy
    return np.column_stack([u, v])


def _fixed(uv: np.ndarray) -> np.ndarray:
    return np.round(uv * (1 << _SHIFT)).astype(np.int32)


def _polyline(img: np.ndarray, uv: np.ndarray, color, t: int, *, closed: bool, halo: bool = True) -> None:
    ok = np.isfinite(uv).all(axis=1)
    if ok.sum() < 2:
        return
    pts = [_fixed(uv[ok]).reshape(-1, 1, 2)]
    if halo:
        cv2.polylines(img, pts, closed, _HALO, t + 2, lineType=cv2.LINE_AA, shift=_SHIFT)
    cv2.polylines(img, pts, closed, tuple(int(c) for c in color), t, lineType=cv2.LINE_AA, shift=_SHIFT)


def _dots(img: np.ndarray, uv: np.ndarray, color, r: int) -> None:
    for u, v in _fixed(uv[np.isfinite(uv).all(axis=1)]):
        cv2.circle(img, (int(u), int(v)), r << _SHIFT, tuple(int(c) for c in color), -1, lineType=cv2.LINE_AA,
                   shift=_SHIFT)


def _ring(point_mm: np.ndarray, normal: np.ndarray, radius_mm: float, n: int = 120) -> np.ndarray:
    """(n, 3) points of the circle of ``radius_mm`` around ``point_mm`` in the plane of ``normal``."""
    a = np.asarray(normal, dtype=np.float64)
    a = a / np.linalg.norm(a)
    ref = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, ref)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    ang = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return point_mm + radius_mm * (np.outer(np.cos(ang), e1) + np.outer(np.sin(ang), e2))


def _band_rings(geometry) -> list[tuple[str, object, np.ndarray]]:
    """``(which, plane, circle (n, 3) mm)`` for the band's ``front`` and ``back`` boundary planes of a
    side view's geometry, those it has."""
    band = geometry.band
    if band is None or not np.isfinite(band.radius_mm):
        return []
    rings = []
    for which, plane in (("front", geometry.front_plane), ("back", geometry.back_plane)):
        if plane is None:
            continue
        along = float((plane.point_mm - band.point_mm) @ band.axis)
        slope = band.slope if np.isfinite(band.slope) else 0.0
        rings.append((which, plane, _ring(plane.point_mm, plane.normal, band.radius_mm + slope * along)))
    return rings


def draw_geometry(
    color,
    geometry,
    intrinsics,
    *,
    scale: float = 1.0,
    origin_px: tuple[float, float] = (0.0, 0.0),
    thickness_px: int | None = None,
) -> np.ndarray:
    """Draw what a view's measurement fitted onto its colour image (or a crop of it).

    Parameters
    ----------
    color : array_like, shape (H, W, 3), uint8
        The capture's colour image, or a crop of it scaled by ``scale``.
    geometry : sunkit.measure.geometry.MeasuredGeometry
        Outline points (green on the model, orange off it), and the fitted ellipse (front) or the
        band's front and back boundary circles (side), white; mm, camera frame.
    intrinsics : sunkit.io.Intrinsics
        The capture's camera (full image).
    scale : float, keyword-only
        Pixels of ``color`` per pixel of the capture.
    origin_px : (float, float), keyword-only
        ``(u, v)`` of the crop's first pixel in the capture, pixels.
    thickness_px : int, optional, keyword-only
        Line width; default as :func:`overlay_masks`.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        A copy of ``color`` with the geometry drawn.
    """
    out = _image(color).copy()
    t = int(thickness_px) if thickness_px is not None else _auto_thickness(out.shape[:2])
    shift = np.asarray(origin_px, dtype=np.float64)

    def uv(points_mm):
        return (project_points(points_mm, intrinsics) - shift) * scale

    if geometry.ellipse is not None:
        _polyline(out, uv(geometry.ellipse.points(180)), FIT_COLOR, t, closed=True)
    for _, _, ring in _band_rings(geometry):
        _polyline(out, uv(ring), FIT_COLOR, t, closed=True)
    if len(geometry.outline_mm):
        pts = uv(geometry.outline_mm)
        r = max(1, t // 2)  # thinner than the mask outlines, which stay visible beside them
        _dots(out, pts[~geometry.on_model], OFF_MODEL_COLOR, r)
        _dots(out, pts[geometry.on_model], ON_MODEL_COLOR, r)
    return out


def draw_legend(image, entries: Sequence[tuple[str, Sequence[int]]], *, title: str | None = None) -> np.ndarray:
    """A small legend box (a colour swatch and a name per entry) in the image's top-left corner.

    Parameters
    ----------
    image : array_like, shape (H, W, 3), uint8
    entries : sequence of (str, RGB triple)
        Name and colour per line.
    title : str, optional, keyword-only
        A first line in white (e.g. the plant and view).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        A copy of ``image`` with the legend.
    """
    out = _image(image).copy()
    h, w = out.shape[:2]
    scale = max(0.35, min(w, h) / 900)
    line_h = int(round(26 * scale)) + 4
    lines = ([(title, None)] if title else []) + list(entries)
    if not lines:
        return out
    width = max(cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] for text, _ in lines)
    box_w, box_h = min(w, width + 2 * line_h), min(h, line_h * len(lines) + 6)
    out[:box_h, :box_w] = (0.35 * out[:box_h, :box_w]).astype(np.uint8)
    for i, (text, rgb) in enumerate(lines):
        y = 4 + line_h * i + line_h // 2
        x = 6
        if rgb is not None:
            cv2.line(out, (x, y), (x + line_h - 6, y), tuple(int(c) for c in rgb), max(2, line_h // 6))
            x += line_h
        cv2.putText(out, text, (x, y + line_h // 3), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1,
                    cv2.LINE_AA)
    return out


def _box(masks: np.ndarray | None, uv: np.ndarray | None, shape: tuple[int, int], margin: float
         ) -> tuple[int, int, int, int]:
    """Crop ``(x0, y0, x1, y1)`` around the masks and projected points, grown by ``margin`` of its side."""
    xs, ys = [], []
    if masks is not None and masks.any():
        rows = np.flatnonzero(masks.any(axis=(0, 2)))
        cols = np.flatnonzero(masks.any(axis=(0, 1)))
        xs += [cols[0], cols[-1] + 1]
        ys += [rows[0], rows[-1] + 1]
    if uv is not None and np.isfinite(uv).all(axis=1).any():
        ok = uv[np.isfinite(uv).all(axis=1)]
        xs += [ok[:, 0].min(), ok[:, 0].max() + 1]
        ys += [ok[:, 1].min(), ok[:, 1].max() + 1]
    h, w = shape
    if not xs:
        return 0, 0, w, h
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    side = max(x1 - x0, y1 - y0) * (1 + 2 * margin)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    bx0, by0 = int(np.clip(np.floor(cx - side / 2), 0, w - 1)), int(np.clip(np.floor(cy - side / 2), 0, h - 1))
    bx1, by1 = int(np.clip(np.ceil(cx + side / 2), bx0 + 1, w)), int(np.clip(np.ceil(cy + side / 2), by0 + 1, h))
    return bx0, by0, bx1, by1


def qc_thumbnail(
    color,
    *,
    masks=None,
    geometry=None,
    intrinsics=None,
    max_side_px: int = 320,
    margin: float = 0.15,
) -> np.ndarray:
    """A crop of the colour image around the head, with the mask outlines and the measured geometry.

    The crop is taken first and the lines are drawn at the thumbnail's own resolution, so they
    stay sharp and visible at any image size.

    Parameters
    ----------
    color : array_like, shape (H, W, 3), uint8
        The capture's colour image (or an overlay PNG of it).
    masks : array_like, shape (C, H, W), bool, optional, keyword-only
        Class masks to outline (:func:`overlay_masks`).
    geometry : MeasuredGeometry, optional, keyword-only
        What the view fitted (:func:`draw_geometry`); needs ``intrinsics``.
    intrinsics : sunkit.io.Intrinsics, optional, keyword-only
    max_side_px : int, keyword-only
        Longer side of the thumbnail, pixels.
    margin : float, keyword-only
        Space around the head, as a share of its size on each side.

    Returns
    -------
    ndarray, shape (h, w, 3), uint8
        ``max(h, w) == max_side_px`` (unless the crop is smaller: it is never enlarged more than 4x).
    """
    img = _image(color)
    mk = None if masks is None else _masks(masks, img.shape[:2])
    if geometry is not None and intrinsics is None:
        raise ValidationError("qc_thumbnail: geometry needs the capture's intrinsics")
    uv = None
    if geometry is not None and len(geometry.outline_mm):
        uv = project_points(geometry.outline_mm, intrinsics)
    x0, y0, x1, y1 = _box(mk, uv, img.shape[:2], margin)
    scale = min(max_side_px / max(x1 - x0, y1 - y0), 4.0)
    size = (max(1, int(round((x1 - x0) * scale))), max(1, int(round((y1 - y0) * scale))))
    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    out = cv2.resize(np.ascontiguousarray(img[y0:y1, x0:x1]), size, interpolation=interp)
    t = max(1, int(round(max(size) / 200)))
    if mk is not None:
        small = np.stack([cv2.resize(m[y0:y1, x0:x1].astype(np.float32), size, interpolation=cv2.INTER_AREA) > 0.5
                          for m in mk])
        out = overlay_masks(out, small, thickness_px=t)
    if geometry is not None:
        out = draw_geometry(out, geometry, intrinsics, scale=scale, origin_px=(x0 - 0.5 + 0.5 / scale,
                                                                                y0 - 0.5 + 0.5 / scale),
                            thickness_px=t)
    return out


def png_bytes(image) -> bytes:
    """An ``(H, W, 3) uint8`` RGB image encoded as PNG (the same bytes for the same pixels)."""
    buf = io.BytesIO()
    Image.fromarray(_image(image)).save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def write_overlay(color, masks, path: str | os.PathLike[str], *, title: str | None = None) -> Path:
    """Write one capture's quality-control PNG: its mask outlines and a legend on the colour image.

    Parameters
    ----------
    color : array_like, shape (H, W, 3), uint8
        The capture's colour image.
    masks : array_like, shape (C, H, W), bool
        Class masks (class 0 ``disc_surface`` outlined cyan, 1 ``disc_edge`` magenta).
    path : path
        The PNG (parent folders created). A measurement run that writes ``OUT/overlays/<row>.png``
        (its 1-based manifest row) has them shown in its report.
    title : str, optional, keyword-only
        The legend's first line, e.g. ``"p0001 side"``.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    mk = _masks(masks, _image(color).shape[:2])
    img = overlay_masks(color, mk)
    names = [_CLASS_NAMES[k] if k < len(_CLASS_NAMES) else f"class {k}" for k in range(mk.shape[0])]
    img = draw_legend(img, [(f"{n} ({int(mk[k].sum())} px)", MASK_COLORS[k % len(MASK_COLORS)])
                            for k, n in enumerate(names)], title=title)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(png_bytes(img))
    return p


def _overlay_names(df) -> list[str]:
    """One PNG name per row: the label file's stem (the colour's without labels), unique by row."""
    stems = [Path(lab).stem if lab else Path(col).stem for lab, col in zip(df["labels"], df["color"], strict=True)]
    counts: dict[str, int] = {}
    for s in stems:
        counts[s] = counts.get(s, 0) + 1
    return [f"{s}.png" if counts[s] == 1 else f"{s}_row{r}.png" for s, r in zip(stems, df["row"], strict=True)]


def write_overlays(samples_csv: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> list[Path | None]:
    """Write one quality-control PNG per labelled capture of a manifest: the mask outlines on its colour.

    The masks are the row's label polygons (for ``sunkit segment`` output: the predictions),
    rasterised as ``sunkit measure --masks labels`` reads them, outlined in the class colours with
    a legend naming the plant, the view and the classes (:func:`write_overlay`).

    Parameters
    ----------
    samples_csv : path
        A manifest (``data_manifests/CONTRACT.md``) with a ``labels`` column.
    out_dir : path
        Folder for the PNGs (created): ``<label file stem>.png``, with ``_row<N>`` added where two
        rows would share a name.

    Returns
    -------
    list of pathlib.Path or None
        Per manifest row, the PNG written, or None for a row without labels or whose files cannot
        be read (logged as a warning).
    """
    df = read_samples(samples_csv, strict=False)
    if "labels" not in df.columns:
        df = df.assign(labels="")
    out = Path(out_dir)
    written: list[Path | None] = []
    for (_, row), name in zip(df.iterrows(), _overlay_names(df), strict=True):
        if not row["labels"] or row.get("row_error"):
            written.append(None)
            continue
        try:
            color = read_color(row["color"])
            masks = rasterize_labels(read_labels(row["labels"], num_classes=2), *color.shape[:2], num_classes=2)
        except (SunkitError, OSError) as e:
            logger.warning("row %s: no overlay (%s)", row["row"], e)
            written.append(None)
            continue
        written.append(write_overlay(color, masks, out / name, title=f"{row['plant_id']} {row['view']}"))
    return written
