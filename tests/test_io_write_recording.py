"""``sunkit.io.realsense.write_recording``: captures recorded as a .db3 that ``import_realsense`` reads back."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from batch_helpers import render_front

from sunkit.errors import ValidationError
from sunkit.io import Capture, import_realsense, read_capture, read_samples
from sunkit.io.realsense import write_recording

pytest.importorskip("pyrealsense2")


def _frames(n: int) -> list[Capture]:
    """``n`` frames of an analytic front view: colour pixel (0, 0) red = k, depth = scene + k mm."""
    cap, _ = render_front(90.0, 480.0)
    frames = []
    for k in range(n):
        color = cap.color.copy()
        color[0, 0] = (k, 0, 0)
        frames.append(Capture(color, cap.depth + np.uint16(k), cap.intrinsics))
    return frames


def test_write_recording_round_trips_through_import_realsense(tmp_path):
    frames = _frames(6)
    rec = write_recording(tmp_path / "front.db3", frames)
    result = import_realsense(rec, tmp_path / "out", plant_id="p1", view="front", frames=3)
    assert len(result.frames) == 3 and not result.undistorted
    for row in read_samples(result.samples_csv).itertuples():
        got = read_capture(row.color, row.depth, row.intrinsics)
        k = int(got.color[0, 0, 0])  # which recorded frame this is
        assert k == int(row.frame)  # the frame number is the frame's index in the list
        assert np.array_equal(got.color, frames[k].color)
        seen = got.depth > 0  # rs.align leaves holes, even at 1:1 intrinsics (rows of them at some depths)
        disc = frames[k].depth < 1000  # the head at 480 mm, the background at 1500 mm
        assert seen[disc].all() and seen.mean() > 0.8
        assert np.array_equal(got.depth[seen], frames[k].depth[seen])
        want = frames[k].intrinsics
        assert (got.intrinsics.width, got.intrinsics.height) == (want.width, want.height)
        for name in ("fx", "fy", "cx", "cy", "depth_scale"):
            assert getattr(got.intrinsics, name) == pytest.approx(getattr(want, name), rel=1e-6), name


def test_write_recording_replaces_an_existing_file(tmp_path):
    path = tmp_path / "r.db3"
    path.write_bytes(b"not a recording")
    write_recording(path, _frames(3))
    result = import_realsense(path, tmp_path / "out", plant_id="p", view="front", frames=1)
    assert result.available >= 2


@pytest.mark.parametrize(
    ("name", "frames", "message"),
    [
        ("r.bag", _frames(2), "writes .db3 files"),
        ("r.db3", [], "no capture to record"),
        ("r.db3", [*_frames(1), "frame"], "capture 1 is a str, expected a Capture"),
    ],
)
def test_write_recording_refuses_what_it_cannot_record(tmp_path, name, frames, message):
    with pytest.raises(ValidationError, match=message):
        write_recording(tmp_path / name, frames)
    assert not (tmp_path / name).exists()


def test_write_recording_refuses_two_cameras_in_one_file(tmp_path):
    first, second = _frames(2)
    other = Capture(second.color, second.depth, dataclasses.replace(second.intrinsics, fx=second.intrinsics.fx * 2))
    with pytest.raises(ValidationError, match="capture 1 has intrinsics .* one recording holds one camera"):
        write_recording(tmp_path / "r.db3", [first, other])


def test_write_recording_refuses_a_frame_rate_below_one(tmp_path):
    with pytest.raises(ValidationError, match="fps must be at least 1, got 0"):
        write_recording(tmp_path / "r.db3", _frames(2), fps=0)
