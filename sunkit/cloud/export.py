"""A capture's whole point cloud, with colours and mask classes, and its export to Open3D and PLY.

:func:`capture_cloud` back-projects every measured depth pixel of a capture (not only the masks),
drops the flying pixels at depth discontinuities, and keeps each point's colour, pixel and mask
class, so that a figure can show the head in its surroundings and a file can carry it to another
tool. Points are ``(N, 3) float64`` millimetres in the camera frame (x right, y down, z forward);
a PLY written here is in millimetres too.

Open3D is imported only by :func:`to_open3d`, :func:`read_cloud_ply` and the writers (with its Jupyter
WebRTC visualiser left off).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sunkit.cloud.project import back_project
from sunkit.errors import DataFileError, ValidationError

__all__ = [
    "BACKGROUND",
    "CLOUD_REGIONS",
    "CaptureCloud",
    "capture_cloud",
    "flying_pixels",
    "from_open3d",
    "read_cloud_ply",
    "save_cloud_ply",
    "to_open3d",
    "write_clouds",
]

BACKGROUND = -1
"""The class of a point outside every mask."""

CLOUD_REGIONS = ("scene", "head", "disc_surface", "disc_edge")
"""What :func:`save_cloud_ply` can write: every point, the points of either mask, or of one class."""

_REGION_CLASSES = {"scene": None, "head": (0, 1), "disc_surface": (0,), "disc_edge": (1,)}


@dataclass(frozen=True, eq=False)
class CaptureCloud:
    """The points of one capture with their colour, pixel and mask class.

    Attributes
    ----------
    points_mm : (N, 3) float64
        Millimetres, camera frame (x right, y down, z forward).
    colors : (N, 3) uint8
        RGB of each point's pixel.
    classes : (N,) int8
        Mask class of each point: 0 ``disc_surface``, 1 ``disc_edge`` (which wins where both masks
        hold the pixel), :data:`BACKGROUND` (-1) outside every mask.
    pixels : (N, 2) int64
        (row, col) of each point's pixel.
    """

    points_mm: np.ndarray
    colors: np.ndarray
    classes: np.ndarray
    pixels: np.ndarray

    def __len__(self) -> int:
        return len(self.points_mm)

    def select(self, keep: np.ndarray) -> CaptureCloud:
        """The points where ``keep`` ((N,) bool, or an index array) selects, every field alike."""
        return CaptureCloud(self.points_mm[keep], self.colors[keep], self.classes[keep], self.pixels[keep])

    def region(self, name: str) -> CaptureCloud:
        """The points of one of :data:`CLOUD_REGIONS` (``scene`` is every point).

        Raises
        ------
        ValidationError
            ``name`` is not one of :data:`CLOUD_REGIONS`.
        """
        if name not in _REGION_CLASSES:
            raise ValidationError(f"region: expected one of {', '.join(CLOUD_REGIONS)}, got {name!r}")
        classes = _REGION_CLASSES[name]
        return self if classes is None else self.select(np.isin(self.classes, classes))


def flying_pixels(depth_mm: np.ndarray, *, jump_mm: float = 20.0) -> np.ndarray:
    """Flying pixels: measured pixels whose depth jumps from a measured 4-neighbour's.

    A depth camera smears depth edges into points between the near and the far surface. The jump
    allowed grows with the square of the range, as depth noise does: ``jump_mm`` at 1 m (and
    nearer), four times that at 2 m, sixteen times at 4 m, judged at the nearer pixel of each pair.
    Pixels beside a pixel without depth are kept.

    Parameters
    ----------
    depth_mm : array_like, shape (H, W), float (mm)
        0 or NaN = no measurement.
    jump_mm : float, keyword-only
        Largest depth step between neighbours at 1 m, mm.

    Returns
    -------
    ndarray, shape (H, W), bool
        True at both pixels of every pair whose step is larger.
    """
    d = np.asarray(depth_mm, dtype=np.float64)
    if d.ndim != 2:
        raise ValidationError(f"depth_mm: expected an (H, W) array, got shape {d.shape}")
    valid = np.isfinite(d) & (d > 0)
    z = np.where(valid, d, np.nan)
    out = np.zeros(d.shape, dtype=bool)
    for a, b, ia, ib in ((z[:-1], z[1:], np.s_[:-1], np.s_[1:]), (z[:, :-1], z[:, 1:], np.s_[:, :-1], np.s_[:, 1:])):
        with np.errstate(invalid="ignore"):
            near = np.fmin(a, b)
            big = np.abs(a - b) > jump_mm * np.maximum(1.0, (near / 1000.0) ** 2)  # NaN pairs compare False
        out[ia] |= big
        out[ib] |= big
    return out & valid


def capture_cloud(capture, masks=None, *, flying_mm: float | None = 20.0) -> CaptureCloud:
    """Every measured depth pixel of a capture as a coloured point, flying pixels dropped.

    Parameters
    ----------
    capture : sunkit.io.Capture
        Colour ``(H, W, 3) uint8``, depth ``(H, W) uint16`` and intrinsics.
    masks : array_like, shape (C, H, W), bool, optional
        Class masks (class 0 ``disc_surface``, 1 ``disc_edge``); gives each point its class.
    flying_mm : float or None, keyword-only
        Drop the "flying pixels" that smear along depth edges: pixels whose depth steps from a
        4-neighbour's by more than this at 1 m, growing with the square of the range
        (:func:`flying_pixels`); None keeps them.

    Returns
    -------
    CaptureCloud
        The points in row-major pixel order.

    Raises
    ------
    ValidationError
        ``masks`` does not have shape ``(C, H, W)`` of the capture.
    """
    h, w = capture.shape
    depth = capture.depth_mm()
    keep = depth > 0
    if flying_mm is not None:
        keep &= ~flying_pixels(depth, jump_mm=float(flying_mm))
    pts, pix = back_project(depth, keep, capture.intrinsics, return_pixels=True)
    classes = np.full(len(pts), BACKGROUND, dtype=np.int8)
    if masks is not None:
        m = np.asarray(masks, dtype=bool)
        if m.ndim != 3 or m.shape[1:] != (h, w):
            raise ValidationError(f"masks: expected (C, {h}, {w}) bool, got shape {m.shape}")
        for k in range(min(m.shape[0], 2)):  # class 1 (the edge) last: it wins where both hold a pixel
            classes[m[k][pix[:, 0], pix[:, 1]]] = k
    return CaptureCloud(pts, capture.color[pix[:, 0], pix[:, 1]], classes, pix)


def _open3d():
    """Open3D, imported on first use; inside a Jupyter kernel its WebRTC visualiser (which sunkit never
    uses) would switch on and print a banner into the cell, so it stays off unless asked for."""
    os.environ.setdefault("OPEN3D_DISABLE_WEB_VISUALIZER", "true")
    import open3d as o3d

    return o3d


def _check_points(points_mm, colors) -> tuple[np.ndarray, np.ndarray | None]:
    pts = np.asarray(points_mm, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValidationError(f"points_mm: expected an (N, 3) array in mm, got shape {pts.shape}")
    if colors is None:
        return pts, None
    c = np.asarray(colors)
    if c.shape != pts.shape:
        raise ValidationError(f"colors: expected ({len(pts)}, 3) RGB (uint8 or float in [0, 1]), got shape {c.shape}")
    c = c.astype(np.float64) / 255.0 if c.dtype == np.uint8 else np.clip(c.astype(np.float64), 0.0, 1.0)
    return pts, c


def to_open3d(points_mm, colors=None):
    """An Open3D point cloud of points (and colours), in mm.

    Parameters
    ----------
    points_mm : array_like, shape (N, 3), float (mm)
        Camera frame (x right, y down, z forward).
    colors : array_like, shape (N, 3), optional
        RGB, uint8 or float in [0, 1].

    Returns
    -------
    open3d.geometry.PointCloud
        ``points`` (mm) and, with ``colors``, ``colors`` as float in [0, 1].
    """
    o3d = _open3d()  # heavy: only when a cloud leaves for Open3D
    pts, c = _check_points(points_mm, colors)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    if c is not None:
        pcd.colors = o3d.utility.Vector3dVector(c)
    return pcd


def from_open3d(pcd) -> tuple[np.ndarray, np.ndarray | None]:
    """The points and colours of an Open3D point cloud.

    Parameters
    ----------
    pcd : open3d.geometry.PointCloud

    Returns
    -------
    points_mm : (N, 3) float64
        In the cloud's unit (mm for clouds sunkit wrote).
    colors : (N, 3) uint8 or None
        RGB, when the cloud has colours.
    """
    pts = np.asarray(pcd.points, dtype=np.float64).copy()
    if not pcd.has_colors():
        return pts, None
    return pts, np.clip(np.round(np.asarray(pcd.colors) * 255.0), 0, 255).astype(np.uint8)


def save_cloud_ply(capture, masks, path: str | os.PathLike[str], *, region: str = "scene",
                   flying_mm: float | None = 20.0) -> Path:
    """Write a capture's coloured point cloud (mm, camera frame) as a binary PLY.

    Parameters
    ----------
    capture : sunkit.io.Capture
        Colour ``(H, W, 3) uint8``, depth ``(H, W) uint16``, intrinsics.
    masks : array_like, shape (C, H, W), bool, or None
        Class masks (class 0 ``disc_surface``, 1 ``disc_edge``); needed for every region but
        ``scene``.
    path : path
        Output ``.ply`` (parent folders created).
    region : str, keyword-only
        One of :data:`CLOUD_REGIONS`: ``scene`` every point, ``head`` the points of either mask,
        ``disc_surface`` or ``disc_edge`` those of one class.
    flying_mm : float or None, keyword-only
        As :func:`capture_cloud`.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValidationError
        An unknown region, a mask region without ``masks``, or a region without any point.
    DataFileError
        The file cannot be written.
    """
    if region not in _REGION_CLASSES:
        raise ValidationError(f"region: expected one of {', '.join(CLOUD_REGIONS)}, got {region!r}")
    if masks is None and region != "scene":
        raise ValidationError(f"region {region!r} needs the class masks, got masks=None")
    cloud = capture_cloud(capture, masks, flying_mm=flying_mm).region(region)
    return _write_ply(cloud, Path(path), region)


def _write_ply(cloud: CaptureCloud, path: Path, region: str) -> Path:
    o3d = _open3d()
    if len(cloud) == 0:
        raise ValidationError(f"{path}: region {region!r} holds no point with depth; nothing to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    if not o3d.io.write_point_cloud(str(path), to_open3d(cloud.points_mm, cloud.colors), write_ascii=False):
        raise DataFileError(f"{path}: Open3D could not write the PLY file")
    return path


def read_cloud_ply(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a PLY point cloud (as :func:`save_cloud_ply` writes it) with Open3D.

    Parameters
    ----------
    path : path

    Returns
    -------
    points_mm : (N, 3) float64
        In the file's unit (mm for files sunkit wrote).
    colors : (N, 3) uint8 or None

    Raises
    ------
    DataFileError
        The file is missing or holds no point.
    """
    o3d = _open3d()
    p = Path(path)
    if not p.is_file():
        raise DataFileError(f"{p}: file not found (expected a PLY point cloud)")
    pcd = o3d.io.read_point_cloud(str(p))
    if len(pcd.points) == 0:
        raise DataFileError(f"{p}: no point read (not a PLY point cloud, or an empty one)")
    return from_open3d(pcd)


def write_clouds(capture, masks, out_dir: str | os.PathLike[str], *, stem: str,
                 flying_mm: float | None = 20.0) -> dict[str, Path]:
    """Write a capture's clouds as PLY files: the scene, and each mask class that holds points.

    Parameters
    ----------
    capture : sunkit.io.Capture
    masks : array_like, shape (C, H, W), bool, or None
        Class masks; None writes the scene only.
    out_dir : path
        Folder (created).
    stem : str, keyword-only
        File name stem: ``<stem>.ply`` (scene), ``<stem>_disc_surface.ply``, ``<stem>_disc_edge.ply``.
    flying_mm : float or None, keyword-only
        As :func:`capture_cloud`.

    Returns
    -------
    dict of str to pathlib.Path
        Region name (``scene``, ``disc_surface``, ``disc_edge``) to the file written; a class
        without points has no file.
    """
    out = Path(out_dir)
    cloud = capture_cloud(capture, masks, flying_mm=flying_mm)
    written = {"scene": _write_ply(cloud, out / f"{stem}.ply", "scene")}
    if masks is not None:
        for region in ("disc_surface", "disc_edge"):
            part = cloud.region(region)
            if len(part):
                written[region] = _write_ply(part, out / f"{stem}_{region}.ply", region)
    return written
