"""One RGB-D capture: colour, aligned uint16 depth and intrinsics."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from sunkit.errors import CaptureError, DataFileError
from sunkit.io.intrinsics import Intrinsics, read_intrinsics, write_intrinsics

__all__ = ["Capture", "read_capture", "write_capture", "read_color", "read_depth"]


@dataclass(frozen=True, eq=False)
class Capture:
    """One RGB-D frame of one plant from one view.

    Parameters
    ----------
    color : (H, W, 3) uint8
        RGB image.
    depth : (H, W) uint16
        Depth in sensor units aligned pixel for pixel with ``color``; metres = value x depth_scale;
        0 = no measurement.
    intrinsics : Intrinsics
        Must match the image size.
    plant_id, view : str or None
        Identity, when known (``view`` is ``front`` or ``side``).
    source : str or None
        Where the capture was read from (for messages).
    """

    color: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics
    plant_id: str | None = None
    view: str | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        src = self.source or "capture"
        c, d = self.color, self.depth
        if not isinstance(c, np.ndarray) or c.ndim != 3 or c.shape[2] != 3 or c.dtype != np.uint8:
            raise CaptureError(f"{src}: colour must be (H, W, 3) uint8, got {_describe(c)}")
        if not isinstance(d, np.ndarray) or d.ndim != 2 or d.dtype != np.uint16:
            raise CaptureError(f"{src}: depth must be (H, W) uint16, got {_describe(d)}")
        if c.shape[:2] != d.shape:
            raise CaptureError(
                f"{src}: colour is {c.shape[1]}x{c.shape[0]} but depth is {d.shape[1]}x{d.shape[0]} "
                "(width x height); they must be aligned pixel for pixel"
            )
        i = self.intrinsics
        if (i.height, i.width) != d.shape:
            raise CaptureError(
                f"{src}: intrinsics say {i.width}x{i.height} but the images are {d.shape[1]}x{d.shape[0]}"
            )

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) in pixels."""
        return self.depth.shape

    def depth_mm(self) -> np.ndarray:
        """Depth in millimetres, (H, W) float64; 0 where there is no measurement."""
        return self.depth.astype(np.float64) * self.intrinsics.mm_per_unit


def _describe(a: object) -> str:
    if isinstance(a, np.ndarray):
        return f"shape {a.shape} dtype {a.dtype}"
    return type(a).__name__


def read_color(path: str | Path) -> np.ndarray:
    """Read an 8-bit colour PNG/JPEG as (H, W, 3) uint8 RGB."""
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"{path}: colour image not found")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataFileError(f"{path}: unreadable or truncated colour image")
    if img.dtype != np.uint8:
        raise CaptureError(f"{path}: colour must be 8-bit, got {img.dtype}")
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    else:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return np.ascontiguousarray(img)


def read_depth(path: str | Path) -> np.ndarray:
    """Read a single-channel uint16 depth PNG as (H, W) uint16 sensor units."""
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"{path}: depth image not found")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataFileError(f"{path}: unreadable or truncated depth image")
    if img.ndim != 2:
        raise CaptureError(f"{path}: depth must be single-channel, got {img.shape[2]} channels")
    if img.dtype != np.uint16:
        raise CaptureError(f"{path}: depth must be uint16 (16-bit PNG), got {img.dtype}")
    return img


def read_capture(
    color_path: str | Path,
    depth_path: str | Path,
    intrinsics_path: str | Path,
    *,
    plant_id: str | None = None,
    view: str | None = None,
) -> Capture:
    """Read one capture and check it against the contract (sizes, dtypes, intrinsics)."""
    color = read_color(color_path)
    depth = read_depth(depth_path)
    intr = read_intrinsics(intrinsics_path)
    if color.shape[:2] != depth.shape:
        raise CaptureError(
            f"{color_path} is {color.shape[1]}x{color.shape[0]} but {depth_path} is "
            f"{depth.shape[1]}x{depth.shape[0]}; colour and depth must be aligned pixel for pixel"
        )
    if (intr.height, intr.width) != depth.shape:
        raise CaptureError(
            f"{intrinsics_path} says {intr.width}x{intr.height} but {depth_path} is "
            f"{depth.shape[1]}x{depth.shape[0]}"
        )
    return Capture(color, depth, intr, plant_id=plant_id, view=view, source=str(color_path))


def write_capture(
    capture: Capture, color_path: str | Path, depth_path: str | Path, intrinsics_path: str | Path
) -> None:
    """Write a capture as PNG colour, 16-bit PNG depth and intrinsics JSON (deterministic bytes)."""
    params = [cv2.IMWRITE_PNG_COMPRESSION, 3]
    if not cv2.imwrite(str(color_path), cv2.cvtColor(capture.color, cv2.COLOR_RGB2BGR), params):
        raise DataFileError(f"{color_path}: could not write colour image")
    if not cv2.imwrite(str(depth_path), capture.depth, params):
        raise DataFileError(f"{depth_path}: could not write depth image")
    write_intrinsics(intrinsics_path, capture.intrinsics)
