"""``sunkit import realsense``: recordings written here with pyrealsense2's software device (.db3, what
pyrealsense2 2.59 records), played back, aligned, written as captures and manifest rows."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pyrealsense2 as rs
import pytest
from batch_helpers import render_front
from rs_recordings import intrinsics, record
from typer.testing import CliRunner

from sunkit.cli import app
from sunkit.errors import DataFileError, ManifestError
from sunkit.io import import_realsense, read_capture, read_intrinsics

runner = CliRunner()
W, H = 160, 120
CX, CY = (W - 1) / 2, (H - 1) / 2


def _front_frames(n: int) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """``n`` frames of an analytic front view: colour pixel (0, 0) red = k, depth = scene + k mm."""
    cap, _ = render_front(90.0, 480.0)
    colors, depths = [], []
    for k in range(n):
        c = cap.color.copy()
        c[0, 0] = (k, 0, 0)
        colors.append(c)
        depths.append(cap.depth + np.uint16(k))
    return colors, depths, cap.depth


def _rows(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "samples.csv", dtype=str, keep_default_na=False)


def _capture(out: Path, row):
    return read_capture(out / row.color, out / row.depth, out / row.intrinsics)


def _cli(recording: Path, out: Path, *extra: str):
    return runner.invoke(app, ["import", "realsense", str(recording), "--out", str(out), *extra])


def test_import_realsense_writes_captures_intrinsics_and_rows(tmp_path):
    colors, depths, scene = _front_frames(12)
    rec = record(tmp_path / "plant1_front.db3", colors, depths)
    res = _cli(rec, tmp_path / "out", "--plant-id", "p1", "--view", "front", "--frames", "3")
    assert res.exit_code == 0, res.output
    rows = _rows(tmp_path / "out")
    assert list(rows.columns[:9]) == ["plant_id", "view", "color", "depth", "intrinsics", "labels", "split",
                                      "frame", "recording"]
    assert len(rows) == 3 and set(rows.plant_id) == {"p1"} and set(rows.view) == {"front"}
    frames = [int(f) for f in rows.frame]
    assert frames == sorted(set(frames)) and rows.recording.tolist() == ["plant1_front.db3"] * 3
    for r, k in zip(rows.itertuples(), frames, strict=True):
        cap = _capture(tmp_path / "out", r)
        assert cap.color.dtype == np.uint8 and cap.depth.dtype == np.uint16 and cap.shape == (H, W)
        assert tuple(cap.color[0, 0]) == (k, 0, 0)  # the colour of recorded frame k
        seen = cap.depth > 0  # rs.align leaves a few holes at 1:1 intrinsics
        assert seen.mean() > 0.9
        assert np.array_equal(cap.depth[seen], scene[seen] + k)  # and its depth
    intr = json.loads((tmp_path / "out" / rows.intrinsics[0]).read_text())
    assert intr == {"width": W, "height": H, "fx": 100.0, "fy": 100.0, "cx": CX, "cy": CY, "depth_scale": 0.001}


def test_import_realsense_spreads_frames_evenly(tmp_path):
    colors, depths, _ = _front_frames(30)
    result = import_realsense(record(tmp_path / "r.db3", colors, depths), tmp_path / "out", plant_id="p1",
                              view="front", frames=3)
    n = result.available
    assert 25 <= n <= 30
    # the framesets with colour and depth: n of the 30 frame numbers, which ones the playback's
    # pairing decides (mostly the last n, sometimes with a gap); each pick is the middle of its third
    # of them, so within 30 - n numbers of where it would be were they the last n
    paired = list(range(30 - n, 30))
    expected = [paired[math.floor((i + 0.5) * n / 3)] for i in range(3)]
    assert len(result.frames) == 3 and list(result.frames) == sorted(set(result.frames))
    assert all(abs(f - e) <= 30 - n for f, e in zip(result.frames, expected, strict=True)), (result.frames, expected)


def test_import_realsense_takes_all_frames_of_a_short_recording(tmp_path):
    colors, depths, _ = _front_frames(4)
    rec = record(tmp_path / "r.db3", colors, depths)
    res = _cli(rec, tmp_path / "out", "--plant-id", "p1", "--view", "side", "--frames", "10")
    assert res.exit_code == 0, res.output
    assert "has only" in res.output and len(_rows(tmp_path / "out")) == int(res.output.split("has only ")[1].split()[0])


def test_import_realsense_reimport_replaces_and_other_views_append(tmp_path):
    colors, depths, _ = _front_frames(12)
    rec = record(tmp_path / "r.db3", colors, depths)
    out = tmp_path / "out"
    first = import_realsense(rec, out, plant_id="017", view="front", frames=3)
    again = import_realsense(rec, out, plant_id="017", view="front", frames=3)
    assert again.frames == first.frames and again.replaced == 3 and len(_rows(out)) == 3
    import_realsense(rec, out, plant_id="017", view="side", frames=2)
    import_realsense(rec, out, plant_id="018", view="front", frames=1)
    rows = _rows(out)
    assert len(rows) == 6 and rows.plant_id.tolist()[:3] == ["017"] * 3  # "017" kept as text
    assert rows.duplicated(["plant_id", "view", "frame"]).sum() == 0
    assert (out / "samples.csv").read_text().count("plant_id,view,color") == 1
    assert len(list((out / "captures").glob("*_color.png"))) == 6


def test_import_realsense_adds_to_an_existing_contract_manifest(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "samples.csv").write_text("plant_id,view,color,depth,intrinsics,site\nold,front,a.png,a_d.png,a.json,x\n")
    colors, depths, _ = _front_frames(6)
    import_realsense(record(tmp_path / "r.db3", colors, depths), out, plant_id="p1", view="front", frames=1)
    rows = _rows(out)
    assert rows.plant_id.tolist() == ["old", "p1"] and rows.site.tolist() == ["x", ""]
    assert rows.frame[0] == "" and rows.frame[1].isdigit()


def test_import_realsense_aligns_depth_to_the_colour_camera(tmp_path):
    # depth f = 100 px, colour f = 200 px, same centre, no baseline: colour pixel u sees depth pixel
    # cx + (u - cx) / 2, whatever the depth; the depth image steps by 10 mm every 10 columns
    step = np.tile((500 + (np.arange(W) // 10) * 10).astype(np.uint16), (H, 1))
    rec = record(tmp_path / "r.db3", [np.zeros((H, W, 3), np.uint8)] * 4, [step] * 4,
                 depth_intr=intrinsics(W, H, 100.0), color_intr=intrinsics(W, H, 200.0))
    result = import_realsense(rec, tmp_path / "out", plant_id="p", view="front", frames=1)
    depth = _capture(tmp_path / "out", _rows(tmp_path / "out").iloc[0]).depth
    u_depth = CX + (np.arange(W) - CX) / 2
    clear = np.abs(u_depth - np.round(u_depth / 10) * 10) > 0.75  # away from a step edge
    expected = 500 + (np.floor(u_depth / 10) * 10).astype(int)
    assert np.array_equal(depth[H // 2, clear], expected[clear])
    assert not result.undistorted


def test_import_realsense_uses_the_depth_to_colour_baseline(tmp_path):
    # a plane at 500 mm seen by a colour camera 50 mm to the right: the image shifts by
    # f * b / z = 100 * 0.05 / 0.5 = 10 px, leaving the first 10 colour columns without depth
    plane = np.full((H, W), 500, np.uint16)
    rec = record(tmp_path / "r.db3", [np.zeros((H, W, 3), np.uint8)] * 4, [plane] * 4, translation_m=(0.05, 0, 0))
    import_realsense(rec, tmp_path / "out", plant_id="p", view="front", frames=1)
    depth = _capture(tmp_path / "out", _rows(tmp_path / "out").iloc[0]).depth
    covered = (depth > 0).mean(axis=0)
    assert covered[:9].max() == 0 and np.mean(covered[11:] > 0.9) > 0.95  # (a few hole columns of rs.align)
    assert set(np.unique(depth)) == {0, 500}


def test_import_realsense_undistorts_a_distorted_colour_stream(tmp_path):
    # colour: Brown-Conrady k1 = 0.3; a blob imaged at the distorted position of the ray (0.5, 0.3)
    # must land at the pinhole position f * (0.5, 0.3) + c after the import
    k1, f = 0.3, 100.0
    x, y = 0.5, 0.3
    scale = 1 + k1 * (x * x + y * y)
    ud, vd = f * x * scale + CX, f * y * scale + CY
    yy, xx = np.mgrid[:H, :W]
    color = np.zeros((H, W, 3), np.uint8)
    color[..., 1] = np.round(200 * np.exp(-((xx - ud) ** 2 + (yy - vd) ** 2) / (2 * 1.5**2))).astype(np.uint8)
    plane = np.full((H, W), 500, np.uint16)
    rec = record(tmp_path / "r.db3", [color] * 3, [plane] * 3, depth_intr=intrinsics(W, H, f),
                 color_intr=intrinsics(W, H, f, model=rs.distortion.brown_conrady, coeffs=(k1, 0, 0, 0, 0)))
    res = _cli(rec, tmp_path / "out", "--plant-id", "p", "--view", "front", "--frames", "1")
    assert res.exit_code == 0, res.output
    assert "was undistorted" in res.output
    row = _rows(tmp_path / "out").iloc[0]
    cap = _capture(tmp_path / "out", row)
    g = cap.color[..., 1].astype(float) * (cap.color[..., 1] >= 20)
    centroid = ((g * xx).sum() / g.sum(), (g * yy).sum() / g.sum())
    assert centroid == pytest.approx((f * x + CX, f * y + CY), abs=0.25)  # distorted: 5 px and 3 px away
    assert read_intrinsics(tmp_path / "out" / row.intrinsics).distortion is None
    assert set(np.unique(cap.depth)) <= {0, 500}
    centre = cap.depth[30:90, 40:120]
    assert (centre == 500).mean() > 0.95


def test_import_realsense_converts_bgr8_colour(tmp_path):
    colors, depths, _ = _front_frames(4)
    rec = record(tmp_path / "r.db3", colors, depths, color_format="bgr8")
    import_realsense(rec, tmp_path / "out", plant_id="p", view="front", frames=1)
    row = _rows(tmp_path / "out").iloc[0]
    color = _capture(tmp_path / "out", row).color
    k = int(row.frame)
    assert tuple(color[0, 0]) == (k, 0, 0) and np.array_equal(color[1:], colors[k][1:])


def _one_line_failure(res, *needles: str) -> str:
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sunkit: error: ") and "Traceback" not in res.output
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def test_import_realsense_without_depth_fails_with_one_line(tmp_path):
    colors, _, _ = _front_frames(4)
    rec = record(tmp_path / "colour_only.db3", colors, None)
    res = _cli(rec, tmp_path / "out", "--plant-id", "p", "--view", "front")
    _one_line_failure(res, str(rec), "has no z16 depth stream (streams: color)")
    assert not (tmp_path / "out" / "samples.csv").exists()


def test_import_realsense_without_colour_fails_with_one_line(tmp_path):
    _, depths, _ = _front_frames(4)
    rec = record(tmp_path / "depth_only.db3", None, depths)
    _one_line_failure(_cli(rec, tmp_path / "out", "--plant-id", "p", "--view", "front"), str(rec),
                      "has no colour stream (streams: depth)")


@pytest.mark.parametrize(("kwargs", "why"), [({"extrinsics": False}, "no depth-to-colour extrinsics"),
                                             ({"depth_units": None}, "records no depth units")])
def test_import_realsense_unalignable_depth_fails_with_one_line(tmp_path, kwargs, why):
    colors, depths, _ = _front_frames(4)
    rec = record(tmp_path / "r.db3", colors, depths, **kwargs)
    _one_line_failure(_cli(rec, tmp_path / "out", "--plant-id", "p", "--view", "front"), str(rec),
                      "depth cannot be aligned to colour", why)


def test_import_realsense_refuses_a_file_that_is_no_recording(tmp_path):
    fake = tmp_path / "broken.db3"
    fake.write_bytes(b"not a database")
    with pytest.raises(DataFileError, match=r"broken\.db3: not a readable RealSense recording"):
        import_realsense(fake, tmp_path / "out", plant_id="p", view="front")
    other = tmp_path / "clip.mp4"
    other.write_bytes(b"")
    with pytest.raises(DataFileError, match=r"clip\.mp4: expected a RealSense recording \(\.bag or \.db3\)"):
        import_realsense(other, tmp_path / "out", plant_id="p", view="front")


def test_import_realsense_checks_its_arguments(tmp_path):
    colors, depths, _ = _front_frames(2)
    rec = record(tmp_path / "r.db3", colors, depths)
    with pytest.raises(ManifestError, match="--view must be one of front, side"):
        import_realsense(rec, tmp_path / "out", plant_id="p", view="top")
    with pytest.raises(ManifestError, match="--plant-id must not be blank"):
        import_realsense(rec, tmp_path / "out", plant_id=" ", view="front")


def test_import_realsense_refuses_two_plant_ids_with_one_file_name(tmp_path):
    colors, depths, _ = _front_frames(4)
    rec = record(tmp_path / "r.db3", colors, depths)
    out = tmp_path / "out"
    import_realsense(rec, out, plant_id="row 1/plant 2", view="front", frames=1)
    before = {p.name: p.read_bytes() for p in (out / "captures").iterdir()}
    assert all(name.startswith("row_1_plant_2_front_") for name in before)
    with pytest.raises(ManifestError, match=r"row 1: plant 'row 1/plant 2' already uses .* and 'row_1_plant_2'"):
        import_realsense(rec, out, plant_id="row_1_plant_2", view="front", frames=1)
    assert {p.name: p.read_bytes() for p in (out / "captures").iterdir()} == before and len(_rows(out)) == 1


def test_import_realsense_says_to_rename_a_ros1_bag_called_db3(tmp_path):
    # pyrealsense2 2.56 and 2.57 wrote ROS1 bags whatever the file name said
    fake = tmp_path / "take1.db3"
    fake.write_bytes(b"#ROSBAG V2.0\n" + bytes(64))
    with pytest.raises(DataFileError, match=r"take1\.db3: this is a ROS1 bag .*rename it to take1\.bag"):
        import_realsense(fake, tmp_path / "out", plant_id="p", view="front")
