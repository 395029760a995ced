"""Small RealSense recordings written on the CPU with pyrealsense2's software device (not a test module).

A ``software_device`` with a depth sensor and a colour sensor is wrapped in an ``rs.recorder``;
frames pushed into its sensors are written to a ``.db3`` file (the only format pyrealsense2 2.59
records), which ``sunkit import realsense`` then plays back like a camera's recording.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyrealsense2 as rs


def intrinsics(width: int, height: int, f_px: float, *, model=None, coeffs=(0.0, 0.0, 0.0, 0.0, 0.0)):
    """rs.intrinsics of a camera whose principal point is the image centre (pixel centres integer)."""
    i = rs.intrinsics()
    i.width, i.height = width, height
    i.ppx, i.ppy = (width - 1) / 2, (height - 1) / 2
    i.fx = i.fy = f_px
    i.model = rs.distortion.none if model is None else model
    i.coeffs = list(coeffs)
    return i


def _stream(kind, fmt, bpp: int, uid: int, intr):
    s = rs.video_stream()
    s.type, s.fmt, s.index, s.uid = kind, fmt, 0, uid
    s.width, s.height, s.fps, s.bpp = intr.width, intr.height, 30, bpp
    s.intrinsics = intr
    return s


def _push(sensor, profile, pixels: np.ndarray, bpp: int, number: int) -> None:
    f = rs.software_video_frame()
    f.pixels = np.ascontiguousarray(pixels)
    f.bpp, f.stride = bpp, bpp * pixels.shape[1]
    f.timestamp = number * 1000.0 / 30
    f.domain = rs.timestamp_domain.hardware_clock
    f.frame_number = number
    f.profile = profile
    sensor.on_video_frame(f)


def record(path: Path, colors: list[np.ndarray] | None, depths: list[np.ndarray] | None, *,
           color_intr=None, depth_intr=None, depth_units: float | None = 0.001,
           translation_m=(0.0, 0.0, 0.0), extrinsics: bool = True, color_format: str = "rgb8") -> Path:
    """Record colour ((H, W, 3) uint8, RGB) and z16 depth ((H, W) uint16) frames as ``path`` (.db3).

    Frame ``k`` of each list gets frame number ``k`` and timestamp ``k / 30`` s. ``colors`` or
    ``depths`` None records that stream not at all; ``depth_units`` None adds no depth-units option
    (so the depth sensor is no depth sensor); ``extrinsics`` False registers no depth-to-colour
    extrinsics; ``translation_m`` is the depth-to-colour translation (metres).
    """
    dev = rs.software_device()
    pushes = []
    if depths is not None:
        h, w = depths[0].shape
        ds = dev.add_sensor("Depth")
        dprof = ds.add_video_stream(_stream(rs.stream.depth, rs.format.z16, 2, 0,
                                            depth_intr or intrinsics(w, h, 100.0)))
        if depth_units is not None:
            ds.add_read_only_option(rs.option.depth_units, depth_units)
        pushes.append((ds, dprof, depths, 2))
    if colors is not None:
        h, w = colors[0].shape[:2]
        cs = dev.add_sensor("Color")
        fmt = getattr(rs.format, color_format)
        cprof = cs.add_video_stream(_stream(rs.stream.color, fmt, 3, 1, color_intr or intrinsics(w, h, 100.0)))
        if color_format == "bgr8":
            colors = [c[..., ::-1] for c in colors]
        pushes.append((cs, cprof, colors, 3))
    if depths is not None and colors is not None and extrinsics:
        e = rs.extrinsics()
        e.rotation = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        e.translation = list(translation_m)
        dprof.register_extrinsics_to(cprof, e)
    recorder = rs.recorder(str(path), dev)
    queue = rs.frame_queue(1000)
    for sensor, prof, _, _ in pushes:
        sensor.open(prof)
        sensor.start(queue)
    for k in range(max(len(frames) for _, _, frames, _ in pushes)):
        for sensor, prof, frames, bpp in pushes:
            _push(sensor, prof.as_video_stream_profile(), frames[k], bpp, k)
    for sensor, _, _, _ in pushes:
        sensor.stop()
        sensor.close()
    del recorder  # closes the file
    return path
