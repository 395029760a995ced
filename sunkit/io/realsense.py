"""RealSense recordings in: ``sunkit import realsense``.

A recording of an Intel RealSense camera (``.bag``, the ROS1 files of SDKs up to 2.57; ``.db3``,
the ROS2 files that pyrealsense2 2.58 and later record) is played back with pyrealsense2, frame by
frame and not in real time, so no frame is skipped. For ``frames`` frames spread evenly over it the
depth frame is aligned to the colour frame (``rs.align``), and each becomes one capture of the data
contract: an 8-bit RGB PNG, a 16-bit depth PNG in the depth sensor's units and an intrinsics JSON
(the colour stream's, with the depth sensor's ``depth_scale``), listed as a row of ``OUT/samples.csv``.

- **Frames**: the recording's framesets that hold both a colour and a depth frame are numbered in
  order; of ``n`` of them, frame ``floor((i + 0.5) * n / K)`` is taken for ``i = 0 .. K-1`` (the
  middle of each of ``K`` equal stretches, so ``K = 1`` takes the middle one). The ``frame`` column
  holds the colour frame's own number in the recording.
- **Distortion**: a colour stream whose distortion is not the identity (a D455 colour camera) is
  undistorted to the pinhole camera with the same ``fx, fy, ppx, ppy``, the colour bilinearly and the
  aligned depth by nearest neighbour (0 where no source pixel exists), with pyrealsense2's own
  ``rs2_project_point_to_pixel``; the JSON then has no distortion.
- **One manifest**: every import into ``OUT`` adds to ``OUT/samples.csv`` (created with its header
  when missing). A row is keyed by ``(plant_id, view, frame)``: importing the same key again replaces
  the row in place and overwrites its files, so a repeated import does not duplicate rows.
- **Refused** (one :class:`~sunkit.errors.SunkitError` naming the file): a file that is not a
  readable recording, one without a colour or a z16 depth stream, one whose depth cannot be aligned
  (no depth units on the depth sensor, no depth-to-colour extrinsics), a colour format other than
  RGB8, BGR8, RGBA8, BGRA8, YUYV or UYVY.
- **Without a camera**: :func:`write_recording` records captures (for instance synthetic ones with
  a known truth, :mod:`sunkit.synth`) as a ``.db3`` through pyrealsense2's software device, so the
  path from a recording to ``plants.csv`` can be tried, and checked, on any machine.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from sunkit.errors import CaptureError, DataFileError, ManifestError, SunkitError, ValidationError
from sunkit.io.capture import Capture, write_capture
from sunkit.io.intrinsics import Intrinsics
from sunkit.io.manifest import REQUIRED_SAMPLE_COLUMNS, SPLITS, VIEWS

__all__ = ["RECORDING_SUFFIXES", "RealsenseImport", "import_realsense", "write_recording"]

RECORDING_SUFFIXES = (".bag", ".db3")
_KEY = ("plant_id", "view", "frame")
_COLUMNS = (*REQUIRED_SAMPLE_COLUMNS, "labels", "split", "frame", "recording")
_POLL_MS = 50
_STALL_MS = 20000  # a playing recording that delivers nothing for this long is broken
_PASSES = 4  # a busy machine's syncer may pair a picked colour frame with no depth frame: play it again


@dataclass(frozen=True)
class RealsenseImport:
    """What :func:`import_realsense` did.

    Parameters
    ----------
    samples_csv : Path
        The manifest (``OUT/samples.csv``).
    frames : tuple of int
        The colour frame numbers written, in order.
    replaced : int
        Rows of an earlier import with the same ``(plant_id, view, frame)`` that were replaced.
    available : int
        Framesets of the recording with both colour and depth.
    undistorted : bool
        Whether the colour stream had a distortion that was removed.
    """

    samples_csv: Path
    frames: tuple[int, ...]
    replaced: int
    available: int
    undistorted: bool


def _pyrealsense():
    try:
        import pyrealsense2 as rs
    except ImportError:
        raise SunkitError("reading a RealSense recording needs pyrealsense2: pip install pyrealsense2") from None
    return rs


def _f32(v: float) -> float:
    """A float32 of the SDK as its shortest decimal (0.001, not 0.0010000000474974513); lossless."""
    return float(str(np.float32(v)))


class _Playback:
    """A recording played back, not in real time, into a syncer (a context manager).

    The playback is paused until every sensor has started: started one by one on a running
    playback, the first sensor's early frames are lost and the colour-depth pairing changes from
    one run to the next.
    """

    def __init__(self, rs, path: Path):
        self.path, self.rs = path, rs
        self.ctx = rs.context()
        try:
            self.device = self.ctx.load_device(str(path))
        except RuntimeError as e:
            with open(path, "rb") as f:
                ros1 = f.read(13) == b"#ROSBAG V2.0\n"
            if ros1 and path.suffix.lower() != ".bag":  # SDKs 2.56-2.57 wrote ROS1 whatever the suffix
                raise DataFileError(f"{path}: this is a ROS1 bag (an SDK before 2.58 recorded it); rename it to "
                                    f"{path.with_suffix('.bag').name}") from None
            raise DataFileError(f"{path}: not a readable RealSense recording ({e})") from None
        self.playback = self.device.as_playback()
        self.playback.set_real_time(False)
        self.sensors = list(self.device.query_sensors())
        self.syncer = rs.syncer(16)

    def __enter__(self) -> _Playback:
        self.playback.pause()
        for s in self.sensors:
            s.open(s.get_stream_profiles())
            s.start(self.syncer)
        self.playback.resume()
        return self

    def __exit__(self, *exc) -> None:
        for s in self.sensors:
            s.stop()
            s.close()
        self.ctx.unload_device(str(self.path))

    def profiles(self):
        return [p for s in self.sensors for p in s.get_stream_profiles()]

    def framesets(self):
        """The framesets holding a colour and a depth frame, in order, until the recording ends."""
        stopped, waited_ms = self.rs.playback_status.stopped, 0
        while True:
            ok, frame = self.syncer.try_wait_for_frames(_POLL_MS)
            if not ok:
                if self.playback.current_status() == stopped:
                    ok, frame = self.syncer.try_wait_for_frames(4 * _POLL_MS)  # what was still in flight
                    if not ok:
                        return
                else:
                    waited_ms += _POLL_MS
                    if waited_ms > _STALL_MS:
                        raise CaptureError(f"{self.path}: the playback delivered no frame for {_STALL_MS / 1000:g} s")
                    continue
            waited_ms = 0
            fs = frame.as_frameset()
            if fs.get_color_frame() and fs.get_depth_frame():
                yield fs


def _streams(rs, pb: _Playback):
    """The colour and z16 depth stream profiles, the depth scale (m/unit); refuses what cannot align."""
    path, profiles = pb.path, pb.profiles()
    found = sorted({str(p.stream_type()).removeprefix("stream.") for p in profiles}) or ["none"]
    color = next((p for p in profiles if p.stream_type() == rs.stream.color), None)
    depth = next((p for p in profiles if p.stream_type() == rs.stream.depth and p.format() == rs.format.z16), None)
    for name, prof in (("colour", color), ("z16 depth", depth)):
        if prof is None:
            raise CaptureError(f"{path}: the recording has no {name} stream (streams: {', '.join(found)})")
    sensor = next((s for s in pb.sensors if s.is_depth_sensor()), None)
    if sensor is None:
        raise CaptureError(f"{path}: depth cannot be aligned to colour: the depth sensor records no depth units")
    try:
        depth.get_extrinsics_to(color)
    except RuntimeError:
        raise CaptureError(f"{path}: depth cannot be aligned to colour: the recording has no depth-to-colour "
                           "extrinsics") from None
    return color.as_video_stream_profile(), sensor.as_depth_sensor().get_depth_scale()


def _rgb(frame, rs, path: Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB copy of a colour frame."""
    fmt, a = frame.profile.format(), np.asanyarray(frame.get_data())
    h, w = frame.get_height(), frame.get_width()
    conversions = {rs.format.rgb8: None, rs.format.bgr8: cv2.COLOR_BGR2RGB, rs.format.rgba8: cv2.COLOR_RGBA2RGB,
                   rs.format.bgra8: cv2.COLOR_BGRA2RGB, rs.format.yuyv: cv2.COLOR_YUV2RGB_YUYV,
                   rs.format.uyvy: cv2.COLOR_YUV2RGB_UYVY}
    if fmt not in conversions:
        raise CaptureError(f"{path}: colour format {str(fmt).removeprefix('format.')} is not supported "
                           "(expected rgb8, bgr8, rgba8, bgra8, yuyv or uyvy)")
    if fmt in (rs.format.yuyv, rs.format.uyvy):
        a = a.reshape(h, w, 2)
    code = conversions[fmt]
    return np.ascontiguousarray(a.copy() if code is None else cv2.cvtColor(a, code))


def _undistort_maps(rs, intr) -> tuple[np.ndarray, np.ndarray] | None:
    """cv2.remap maps from the pinhole image to the distorted one, (H, W) float32 each; None if identity."""
    polynomial = (rs.distortion.brown_conrady, rs.distortion.inverse_brown_conrady,
                  rs.distortion.modified_brown_conrady)
    if intr.model == rs.distortion.none or (intr.model in polynomial and not any(intr.coeffs)):
        return None
    h, w = intr.height, intr.width
    project = rs.rs2_project_point_to_pixel
    xs = [(u - intr.ppx) / intr.fx for u in range(w)]
    maps = np.array([project(intr, [x, (v - intr.ppy) / intr.fy, 1.0]) for v in range(h) for x in xs],
                    dtype=np.float32).reshape(h, w, 2)
    return maps[..., 0].copy(), maps[..., 1].copy()


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "plant"


def _read_manifest(csv: Path) -> pd.DataFrame:
    if not csv.is_file():
        return pd.DataFrame(columns=list(_COLUMNS))
    try:
        df = pd.read_csv(csv, dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise ManifestError(f"{csv}: not a readable CSV ({str(e).strip().splitlines()[0]})") from None
    missing = [c for c in REQUIRED_SAMPLE_COLUMNS if c not in df.columns]
    if missing:
        raise ManifestError(f"{csv}: missing required column(s) {', '.join(missing)}; sunkit import realsense "
                            "adds to a samples.csv of the data contract")
    for c in _COLUMNS:
        if c not in df.columns:
            df[c] = ""
    return df


def _check_names(old: pd.DataFrame, key_of_color: dict[str, tuple[str, str, str]], csv: Path) -> None:
    """Refuse colour paths that a row of another key already uses (two plant IDs, one file name)."""
    for i, r in enumerate(old[["color", *_KEY]].itertuples(index=False)):
        key = key_of_color.get(r.color)
        if key is not None and key != tuple(r[1:]):
            raise ManifestError(f"{csv}, row {i + 1}: plant {r.plant_id!r} already uses {r.color}; plant IDs "
                                f"{r.plant_id!r} and {key[0]!r} give the same file names")


def _merge_rows(old: pd.DataFrame, new: list[dict]) -> tuple[pd.DataFrame, int]:
    """``old`` with ``new`` rows replacing those of the same key, the rest appended; and the count replaced."""
    old = old.copy()
    index = {tuple(r): i for i, r in enumerate(old[list(_KEY)].itertuples(index=False))}
    replaced, extra = 0, []
    for row in new:
        i = index.get(tuple(row[k] for k in _KEY))
        if i is None:
            extra.append(row)
        else:
            for k, v in row.items():
                old.loc[old.index[i], k] = v
            replaced += 1
    out = pd.concat([old, pd.DataFrame(extra, columns=list(_COLUMNS))], ignore_index=True) if extra else old
    return out.fillna(""), replaced


def import_realsense(recording: str | Path, out_dir: str | Path, *, plant_id: str, view: str, frames: int = 5,
                     split: str = "") -> RealsenseImport:
    """Write ``frames`` captures of a RealSense recording and add them to ``out_dir/samples.csv``.

    Parameters
    ----------
    recording : str or Path
        A ``.bag`` (ROS1) or ``.db3`` (ROS2) file with a colour and a z16 depth stream.
    out_dir : str or Path
        Output folder (created): ``captures/<plant>_<view>_<frame>_{color.png,depth.png,intrinsics.json}``
        and ``samples.csv``, whose paths are relative to it.
    plant_id : str, keyword-only
        The plant these frames show (not blank).
    view : {"front", "side"}, keyword-only
        The view.
    frames : int, keyword-only
        How many frames to take, spread evenly (see the module notes); all of them when the recording
        has fewer.
    split : str, keyword-only
        The ``split`` cell of the new rows (``train``, ``val``, ``test`` or blank).

    Returns
    -------
    RealsenseImport
        The manifest path, the frame numbers written and how many earlier rows were replaced.

    Raises
    ------
    DataFileError
        The recording is missing or unreadable.
    CaptureError
        The recording cannot give aligned captures (see the module notes).
    ManifestError
        ``out_dir/samples.csv`` exists but is not a manifest, or an argument is invalid.
    """
    path, out = Path(recording), Path(out_dir)
    plant_id = str(plant_id).strip()
    if not plant_id:
        raise ManifestError("--plant-id must not be blank")
    if view not in VIEWS:
        raise ManifestError(f"--view must be one of {', '.join(VIEWS)}, got {view!r}")
    if split not in ("", *SPLITS):
        raise ManifestError(f"--split must be one of {', '.join(SPLITS)} or blank, got {split!r}")
    if frames < 1:
        raise ManifestError(f"--frames must be at least 1, got {frames}")
    if not path.is_file():
        raise DataFileError(f"{path}: recording not found")
    if path.suffix.lower() not in RECORDING_SUFFIXES:
        raise DataFileError(f"{path}: expected a RealSense recording ({' or '.join(RECORDING_SUFFIXES)})")
    rs = _pyrealsense()
    csv = out / "samples.csv"
    manifest = _read_manifest(csv)

    with _Playback(rs, path) as pb:  # pass 1: which framesets there are
        _streams(rs, pb)
        numbers = [fs.get_color_frame().get_frame_number() for fs in pb.framesets()]
    if not numbers:
        raise CaptureError(f"{path}: no frame of the recording holds both a colour and a depth image")
    n = len(numbers)
    k = min(frames, n)
    picks = sorted({numbers[math.floor((i + 0.5) * n / k)] for i in range(k)})

    stems = {k: f"captures/{_safe(plant_id)}_{view}_{k:06d}" for k in picks}
    _check_names(manifest, {f"{stem}_color.png": (plant_id, view, str(k)) for k, stem in stems.items()}, csv)
    (out / "captures").mkdir(parents=True, exist_ok=True)
    align, rows, maps = rs.align(rs.stream.color), {}, None
    for _ in range(_PASSES):  # pass 2 (and more): align and write the picked ones
        with _Playback(rs, path) as pb:
            color_profile, depth_scale = _streams(rs, pb)
            ci = color_profile.get_intrinsics()
            maps = _undistort_maps(rs, ci)
            intr = Intrinsics(width=ci.width, height=ci.height, fx=_f32(ci.fx), fy=_f32(ci.fy), cx=_f32(ci.ppx),
                              cy=_f32(ci.ppy), depth_scale=_f32(depth_scale))
            for fs in pb.framesets():
                number = fs.get_color_frame().get_frame_number()
                if number not in picks or number in rows:
                    continue
                aligned = align.process(fs)
                color = _rgb(aligned.get_color_frame(), rs, path)
                depth = np.asanyarray(aligned.get_depth_frame().get_data()).copy()
                if maps is not None:
                    color = cv2.remap(color, *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
                    depth = cv2.remap(depth, *maps, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
                stem = stems[number]
                cap = Capture(color, depth, intr, plant_id=plant_id, view=view, source=f"{path}, frame {number}")
                write_capture(cap, out / f"{stem}_color.png", out / f"{stem}_depth.png",
                              out / f"{stem}_intrinsics.json")
                rows[number] = {"plant_id": plant_id, "view": view, "color": f"{stem}_color.png",
                                "depth": f"{stem}_depth.png", "intrinsics": f"{stem}_intrinsics.json", "labels": "",
                                "split": split, "frame": str(number), "recording": path.name}
        if all(k in rows for k in picks):
            break
    lost = [k for k in picks if k not in rows]
    if lost:
        raise CaptureError(f"{path}: frame(s) {', '.join(map(str, lost))} were not delivered with a depth frame "
                           f"again in {_PASSES} passes of the playback")
    table, replaced = _merge_rows(manifest, [rows[k] for k in picks])
    tmp = csv.with_name(f".{csv.name}.tmp")
    table.to_csv(tmp, index=False, lineterminator="\n")
    os.replace(tmp, csv)
    return RealsenseImport(csv, tuple(picks), replaced, n, maps is not None)


def _software_stream(rs, kind, fmt, bpp: int, uid: int, intr: Intrinsics, fps: int):
    """A software-device video stream of these intrinsics (no distortion)."""
    ri = rs.intrinsics()
    ri.width, ri.height, ri.fx, ri.fy, ri.ppx, ri.ppy = intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy
    ri.model, ri.coeffs = rs.distortion.none, [0.0] * 5
    s = rs.video_stream()
    s.type, s.fmt, s.index, s.uid, s.bpp, s.fps = kind, fmt, 0, uid, bpp, fps
    s.width, s.height, s.intrinsics = intr.width, intr.height, ri
    return s


def write_recording(path: str | Path, captures: list[Capture], *, fps: int = 30) -> Path:
    """Record captures as a RealSense recording (``.db3``), as a camera streaming them would.

    A pyrealsense2 ``software_device`` with a depth sensor (z16, depth units = the captures'
    ``depth_scale``) and a colour sensor (rgb8), both with the captures' intrinsics and an identity
    depth-to-colour extrinsic (the depth is already aligned to the colour image), is recorded with
    ``rs.recorder``; frame ``k`` of the file is ``captures[k]``, frame number ``k``, timestamp
    ``k / fps`` s. No camera is needed: it serves to try the path from a recording to
    ``plants.csv``, or to check it with synthetic captures of known truth.

    :func:`import_realsense` reads such a file back to the same colour pixels, depth units and
    intrinsics (to float32 precision). Its depth goes through ``rs.align`` as a camera's would:
    even at these 1:1 intrinsics that leaves some depth pixels empty (a few per cent; at some
    distances whole rows or columns, from rounding in its projection) and moves some values at depth
    edges by a pixel; the other depth pixels come back unchanged. The playback pairs colour and
    depth per frameset and may drop the first frame: record a frame more than you mean to import.

    Parameters
    ----------
    path : str or Path
        The ``.db3`` file to write (what pyrealsense2 2.58 and later record); replaced when it exists.
    captures : list of Capture
        The frames, in order: colour (H, W, 3) uint8 RGB, depth (H, W) uint16 aligned to it, all with
        one set of intrinsics (no distortion).
    fps : int, keyword-only
        Frame rate of both streams (frames per second).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValidationError
        No capture, something that is not a :class:`~sunkit.io.Capture`, a suffix other than
        ``.db3``, ``fps`` below 1, or captures with different intrinsics (the message names the
        first one that differs).
    """
    path = Path(path)
    if path.suffix.lower() != ".db3":
        raise ValidationError(f"{path}: write_recording writes .db3 files (ROS2), got {path.suffix or 'no suffix'}")
    if not captures:
        raise ValidationError(f"{path}: no capture to record")
    if int(fps) < 1:
        raise ValidationError(f"{path}: fps must be at least 1, got {fps}")
    bad = next((k for k, c in enumerate(captures) if not isinstance(c, Capture)), None)
    if bad is not None:
        raise ValidationError(f"{path}: capture {bad} is a {type(captures[bad]).__name__}, expected a Capture")
    intr = captures[0].intrinsics
    for k, cap in enumerate(captures):
        if cap.intrinsics != intr:
            raise ValidationError(f"{path}: capture {k} has intrinsics {cap.intrinsics}, capture 0 has {intr}; "
                                  "one recording holds one camera")
    rs = _pyrealsense()
    dev = rs.software_device()
    depth_sensor, color_sensor = dev.add_sensor("Depth"), dev.add_sensor("Color")
    dprof = depth_sensor.add_video_stream(_software_stream(rs, rs.stream.depth, rs.format.z16, 2, 0, intr, fps))
    cprof = color_sensor.add_video_stream(_software_stream(rs, rs.stream.color, rs.format.rgb8, 3, 1, intr, fps))
    depth_sensor.add_read_only_option(rs.option.depth_units, float(intr.depth_scale))
    identity = rs.extrinsics()
    identity.rotation, identity.translation = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0]
    dprof.register_extrinsics_to(cprof, identity)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)
    recorder = rs.recorder(str(path), dev)
    queue = rs.frame_queue(len(captures) * 2 + 2)  # the recorder writes what the sensors deliver
    streams = ((depth_sensor, dprof, 2, "depth"), (color_sensor, cprof, 3, "color"))
    for sensor, prof, _, _ in streams:
        sensor.open(prof)
        sensor.start(queue)
    for k, cap in enumerate(captures):
        for sensor, prof, bpp, field in streams:
            pixels = np.ascontiguousarray(getattr(cap, field))
            f = rs.software_video_frame()
            f.pixels, f.bpp, f.stride = pixels, bpp, bpp * pixels.shape[1]
            f.timestamp, f.domain, f.frame_number = k * 1000.0 / fps, rs.timestamp_domain.hardware_clock, k
            f.profile = prof.as_video_stream_profile()
            sensor.on_video_frame(f)
    for sensor, _, _, _ in streams:
        sensor.stop()
        sensor.close()
    del recorder  # closes the file
    return path
