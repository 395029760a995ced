"""One view's measurement state: the capture cropped to the window around its masks, and its flags.

Every step of a view's measurement is local to its regions, so it works in the window around
them: an organised depth image keeps its geometry under cropping when the principal point moves
with the window. :class:`ViewWindow` holds that window (depth in mm, shifted intrinsics, masks),
the configuration, and what the steps collect on the way (quality flags, point count, depth fill).
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from sunkit.cloud.denoise import depth_inliers
from sunkit.cloud.project import back_project, touches_border, valid_depth
from sunkit.errors import MeasurementError
from sunkit.measure.config import MeasureConfig
from sunkit.measure.outline import class_polygons, region_boundary_px

__all__ = ["SURFACE", "EDGE", "ViewWindow", "mask_box", "mask_window", "window_pad_px"]

#: class indices of the masks: disc_surface, disc_edge
SURFACE, EDGE = 0, 1


def mask_box(masks: np.ndarray) -> tuple[int, int, int, int] | None:
    """The bounding box of every mask pixel: rows ``y0:y1`` and columns ``x0:x1``, or None when every
    mask of ``masks`` ((C, H, W) bool) is empty."""
    union = masks.any(0)
    rows = np.flatnonzero(union.any(1))
    if len(rows) == 0:
        return None
    cols = np.flatnonzero(union.any(0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def mask_window(masks: np.ndarray, pad_px: int, box: tuple[int, int, int, int] | None = None
                ) -> tuple[int, int, int, int]:
    """The window around every mask pixel: the union bounding box grown by ``pad_px``.

    Parameters
    ----------
    masks : (C, H, W) bool
        Class masks.
    pad_px : int
        Margin added on every side, pixels (clipped to the image).
    box : (y0, y1, x0, x1), optional
        :func:`mask_box` of ``masks`` when it is known already.

    Returns
    -------
    y0, y1, x0, x1 : int
        Rows ``y0:y1`` and columns ``x0:x1`` of the window; the whole image when every mask is empty.
    """
    _, h, w = masks.shape
    box = mask_box(masks) if box is None else box
    if box is None:
        return 0, h, 0, w
    y0, y1, x0, x1 = box
    return max(y0 - pad_px, 0), min(y1 + pad_px, h), max(x0 - pad_px, 0), min(x1 + pad_px, w)


def window_pad_px(cfg: MeasureConfig) -> int:
    """Margin of a view's measuring window around its masks, pixels (room for the depth filters)."""
    return max(16, cfg.outlier_window_px // 2 + cfg.erode_px + 2)


class ViewWindow:
    """Mutable state of one view's measurement, in the window around its masks.

    Parameters
    ----------
    capture : sunkit.io.Capture
        The whole capture (uint16 depth, intrinsics with ``mm_per_unit``).
    masks : (C, H, W) bool
        Class masks of the whole image (class 0 disc_surface, 1 disc_edge).
    view : {"front", "side"}
    cfg : MeasureConfig
    polygons : dict, list of LabelInstance or None
        Sub-pixel outlines (as in :func:`sunkit.measure.measure_view`).
    depth_mm : (h', w') float64, optional, keyword-only
        The capture's depth in mm over a window that contains this view's window (the one
        depth-to-mm conversion of a capture), its top-left pixel at image pixel ``depth_origin``;
        default: converted here from ``capture.depth``.
    depth_origin : (int, int), keyword-only
        Image pixel ``(x0, y0)`` of ``depth_mm``'s top-left pixel.
    box : (y0, y1, x0, x1), optional, keyword-only
        :func:`mask_box` of ``masks`` when it is known already.

    Attributes
    ----------
    depth : (h, w) float64
        Depth of the window, mm (0 = no measurement).
    masks : (C, h, w) bool
        The masks cropped to the window.
    intr : sunkit.io.Intrinsics
        Intrinsics of the window (principal point shifted, size of the window).
    image_size : (int, int)
        ``(width, height)`` of the whole image.
    origin : (int, int)
        Image pixel ``(x0, y0)`` of the window's top-left pixel.
    border : list of bool
        Per class: the mask touches the whole image's border.
    flags : list of str
        Quality flags raised so far, in order, each once.
    n_points : int
        Interior depth points of the measured region.
    fill_fraction : float
        Share of the measured region's pixels with depth (NaN until :meth:`check_region`).
    """

    def __init__(self, capture, masks: np.ndarray, view: str, cfg: MeasureConfig, polygons, *,
                 depth_mm: np.ndarray | None = None, depth_origin: tuple[int, int] = (0, 0),
                 box: tuple[int, int, int, int] | None = None) -> None:
        h, w = masks.shape[1:]
        y0, y1, x0, x1 = mask_window(masks, window_pad_px(cfg), box)
        self.image_size = (w, h)
        self.origin = (x0, y0)
        self.border = [touches_border(m) for m in masks]  # against the whole image's border
        intr = capture.intrinsics
        self.intr = replace(intr, cx=intr.cx - x0, cy=intr.cy - y0, width=x1 - x0, height=y1 - y0)
        if depth_mm is None:
            self.depth = capture.depth[y0:y1, x0:x1].astype(np.float64) * intr.mm_per_unit
        else:
            ox, oy = depth_origin
            self.depth = np.ascontiguousarray(depth_mm[y0 - oy : y1 - oy, x0 - ox : x1 - ox])
        self.masks = masks[:, y0:y1, x0:x1]
        self.view = view
        self.cfg = cfg
        self.polygons = polygons
        self.flags: list[str] = []
        self.n_points = 0
        self.fill_fraction = float("nan")
        self._boundary: dict[int, np.ndarray] = {}
        self._mask_outline: set[int] = set()  # classes whose outline comes from the mask, not polygons

    def flag(self, name: str) -> None:
        """Raise the quality flag ``name`` (once)."""
        if name not in self.flags:
            self.flags.append(name)

    def check_region(self, cls: int) -> None:
        """Set ``fill_fraction`` of class ``cls``'s mask; flag low depth fill and a mask on the border."""
        mask = self.masks[cls]
        n = int(mask.sum())
        self.fill_fraction = float(np.count_nonzero(valid_depth(self.depth[mask])) / n) if n else 0.0
        if self.fill_fraction < self.cfg.min_fill:
            self.flag("low_depth_fill")
        if self.border[cls]:
            self.flag("mask_touches_border")

    def inlier_pixels(self, mask: np.ndarray) -> np.ndarray:
        """(h, w) bool: the mask's eroded interior without depth outliers (``MeasureConfig`` settings)."""
        cfg = self.cfg
        return depth_inliers(
            self.depth, mask, erode_px=cfg.erode_px, window_px=cfg.outlier_window_px, k_mad=cfg.outlier_k_mad,
            min_jump_mm=cfg.outlier_min_mm,
        )

    def interior_points(self, mask: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Interior depth points of a region.

        Parameters
        ----------
        mask : (h, w) bool
            The region in the window.
        name : str
            The region's class name, for the error message.

        Returns
        -------
        points : (N, 3) float64
            Camera-frame points, mm, of :meth:`inlier_pixels` (every valid pixel of a region too
            small for that).
        inliers : (h, w) bool
            The pixels they come from.

        Raises
        ------
        MeasurementError
            Fewer than ``MeasureConfig.min_points`` points (flag ``too_few_points``).
        """
        cfg = self.cfg
        inl = self.inlier_pixels(mask)
        n = int(inl.sum())
        if n < cfg.min_points:
            # small regions: fall back to every valid pixel before giving up
            inl = mask & valid_depth(self.depth)
            n = int(inl.sum())
        if n < cfg.min_points:
            self.flag("too_few_points")
            raise MeasurementError(
                f"only {n} valid depth points inside the {name} mask ({int(mask.sum())} px); need at least "
                f"{cfg.min_points}"
            )
        return back_project(self.depth, inl, self.intr), inl

    def outer_ring_points(self, inliers: np.ndarray) -> np.ndarray:
        """(K, 3) float64 camera-frame points (mm) of the outermost inlier pixels (a one-pixel ring)."""
        ring = inliers & ~cv2.erode(inliers.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        return back_project(self.depth, ring, self.intr)

    def replace_mask(self, cls: int, mask: np.ndarray) -> None:
        """Replace class ``cls``'s mask by a part of it (e.g. after a depth split).

        The class's outline is then taken from the new mask's pixel cracks: its label polygons
        outline the old region.

        Parameters
        ----------
        cls : int
            Class index.
        mask : (h, w) bool
            The new mask, in the window.
        """
        self.masks = self.masks.copy()
        self.masks[cls] = mask
        self._mask_outline.add(cls)
        self._boundary.pop(cls, None)

    def boundary(self, mask: np.ndarray, cls: int) -> np.ndarray:
        """(K, 2) float64 sub-pixel outline (u, v) of class ``cls`` in the window (computed once).

        From the class's polygons when given, else from ``mask``'s pixel cracks
        (:func:`sunkit.measure.outline.region_boundary_px`).
        """
        if cls not in self._boundary:
            polys = None if cls in self._mask_outline else class_polygons(self.polygons, cls)
            self._boundary[cls] = region_boundary_px(mask, polys, offset_px=self.cfg.boundary_offset_px,
                                                     image_size=self.image_size, origin=self.origin)
        return self._boundary[cls]

    def check_plausible(self, diameter: float, thickness: float) -> None:
        """Flag and fail sizes outside the plausible ranges (a number known to be wrong is not kept).

        Parameters
        ----------
        diameter, thickness : float
            The view's numbers, mm (NaN = not measured, not checked).

        Raises
        ------
        MeasurementError
            A size outside ``MeasureConfig.diameter_range_mm`` / ``thickness_range_mm``, or a
            thickness above ``max_thickness_ratio`` x the diameter (flags ``implausible_*``).
        """
        cfg = self.cfg
        why = []
        lo, hi = cfg.diameter_range_mm
        if np.isfinite(diameter) and not lo <= diameter <= hi:
            self.flag("implausible_diameter")
            why.append(f"diameter {diameter:.1f} mm outside {lo:g}-{hi:g} mm")
        lo, hi = cfg.thickness_range_mm
        if np.isfinite(thickness) and not lo <= thickness <= hi:
            self.flag("implausible_thickness")
            why.append(f"thickness {thickness:.1f} mm outside {lo:g}-{hi:g} mm")
        elif np.isfinite(thickness) and np.isfinite(diameter) and thickness > cfg.max_thickness_ratio * diameter:
            self.flag("implausible_thickness")
            why.append(f"thickness {thickness:.1f} mm exceeds {cfg.max_thickness_ratio:g} x the band width "
                       f"{diameter:.1f} mm")
        if why:
            raise MeasurementError("implausible size: " + "; ".join(why))
