"""Disc tilt from the 3-D head axis (the disc normal)."""

from __future__ import annotations

import numpy as np

__all__ = ["disc_tilt"]


def disc_tilt(normal: np.ndarray) -> tuple[float, float]:
    """Angles of the head axis to the camera axis and to the horizontal.

    Parameters
    ----------
    normal : (3,) float
        Head axis (disc normal) in the camera frame, pointing out of the disc face.

    Returns
    -------
    tilt_camera_deg : float
        Angle between the axis line and the optical axis, in [0, 90] (0 = facing the camera).
    tilt_horizontal_deg : float
        Elevation of the axis above the horizontal plane, in [-90, 90] (positive = the disc faces
        upwards). The camera's image rows are assumed horizontal (no roll): camera y is down.
    """
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    cam = float(np.degrees(np.arccos(np.clip(abs(n[2]), 0.0, 1.0))))
    hor = float(np.degrees(np.arcsin(np.clip(-n[1], -1.0, 1.0))))
    return cam, hor
