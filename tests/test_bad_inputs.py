"""The bad-input catalogue: each broken input fails its own row (or the run, for the manifest) clearly.

Row-level problems: the row is ``failed`` with a reason naming the file or field, the run completes,
and every other row of views.csv and plants.csv is byte-for-byte what a clean run writes.
Manifest-level problems: ``sunkit measure`` prints one ``sunkit: error:`` line and exits non-zero.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from sunkit.batch import run_measure
from sunkit.cli import app

sys.path.insert(0, str(Path(__file__).parent))
import batch_helpers as bh  # noqa: E402


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    return bh.write_dataset(tmp_path_factory.mktemp("pristine"))


@pytest.fixture(scope="module")
def clean(pristine, tmp_path_factory) -> dict[str, list[str]]:
    out = tmp_path_factory.mktemp("clean_out")
    run_measure(pristine, out, masks="labels", progress=False)
    return _lines(out)


@pytest.fixture
def data(pristine, tmp_path) -> Path:
    """A private copy of the clean dataset to break; returns its samples.csv."""
    folder = tmp_path / "data"
    shutil.copytree(pristine.parent, folder)
    return folder / "samples.csv"


def _lines(out: Path) -> dict[str, list[str]]:
    return {name: (out / f"{name}.csv").read_text().splitlines() for name in ("views", "plants")}


def _run(csv: Path, tmp_path: Path) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, list[str]]]:
    out = tmp_path / "out"
    views, plants = run_measure(csv, out, masks="labels", progress=False)
    lines = _lines(out)
    for line in lines["views"] + lines["plants"]:
        assert "<NA>" not in line and ",nan" not in line.lower() and ",None" not in line
    return views, plants, lines


def _row(views: pd.DataFrame, plant_id: str, view: str) -> pd.Series:
    hit = views[(views["plant_id"] == plant_id) & (views["view"] == view)]
    assert len(hit) >= 1
    return hit.iloc[-1]


def _assert_others_clean(got: dict, clean: dict, *, bad_view_line: int, bad_plant: str | None) -> None:
    """All lines but the broken view's line (1-based data row) and its plant's line are unchanged."""
    assert got["views"][0] == clean["views"][0]
    assert [ln for i, ln in enumerate(got["views"]) if i != bad_view_line] == [
        ln for i, ln in enumerate(clean["views"]) if i != bad_view_line
    ]
    keep = [ln for ln in clean["plants"] if not ln.startswith(f"{bad_plant},")]
    assert [ln for ln in got["plants"] if not ln.startswith(f"{bad_plant},")] == keep


def _assert_failed(views, plants, plant_id, view, *, pattern: str) -> None:
    row = _row(views, plant_id, view)
    assert row["status"] == "failed"
    assert pattern in row["error"], row["error"]
    assert pd.isna(row["diameter_mm"]) and pd.isna(row["thickness_mm"])
    plant = plants[plants["plant_id"] == plant_id].iloc[0]
    assert plant["status"] == "partial"
    assert f"{view} view failed" in plant["error"]


# Row index in views.csv lines (header = 0): p1 front 1, p1 side 2, p2 front 3, p2 side 4, p3 ... 8.


def test_truncated_color_png_fails_its_row(data, clean, tmp_path):
    path = data.parent / "p2_front_color.png"
    path.write_bytes(path.read_bytes()[:200])
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p2", "front", pattern="DataFileError: ")
    assert "p2_front_color.png: unreadable or truncated" in _row(views, "p2", "front")["error"]
    _assert_others_clean(got, clean, bad_view_line=3, bad_plant="p2")


def test_unreadable_depth_png_fails_its_row(data, clean, tmp_path):
    (data.parent / "p1_side_depth.png").write_bytes(b"this is not a png at all" * 10)
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p1", "side", pattern="p1_side_depth.png: unreadable or truncated depth")
    _assert_others_clean(got, clean, bad_view_line=2, bad_plant="p1")


def test_missing_file_fails_its_row(data, clean, tmp_path):
    (data.parent / "p3_side_depth.png").unlink()
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p3", "side", pattern="p3_side_depth.png: depth image not found")
    _assert_others_clean(got, clean, bad_view_line=6, bad_plant="p3")


def test_color_depth_size_mismatch_fails_its_row(data, clean, tmp_path):
    cv2.imwrite(str(data.parent / "p4_front_depth.png"), np.full((100, 150), 500, np.uint16))
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p4", "front", pattern="CaptureError: ")
    assert "aligned pixel for pixel" in _row(views, "p4", "front")["error"]
    _assert_others_clean(got, clean, bad_view_line=7, bad_plant="p4")


def test_8bit_depth_fails_its_row(data, clean, tmp_path):
    cv2.imwrite(str(data.parent / "p2_side_depth.png"), np.full((bh.HEIGHT, bh.WIDTH), 200, np.uint8))
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p2", "side", pattern="depth must be uint16 (16-bit PNG), got uint8")
    _assert_others_clean(got, clean, bad_view_line=4, bad_plant="p2")


def test_intrinsics_missing_key_fails_its_row(data, clean, tmp_path):
    path = data.parent / "p1_front.json"
    raw = json.loads(path.read_text())
    del raw["fx"]
    path.write_text(json.dumps(raw))
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p1", "front", pattern="IntrinsicsError: ")
    assert "missing key(s) 'fx'" in _row(views, "p1", "front")["error"]
    _assert_others_clean(got, clean, bad_view_line=1, bad_plant="p1")


def test_intrinsics_nonpositive_focal_length_fails_its_row(data, clean, tmp_path):
    path = data.parent / "p3_front.json"
    raw = json.loads(path.read_text())
    raw["fy"] = 0
    path.write_text(json.dumps(raw))
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p3", "front", pattern="'fy' (focal length) must be positive")
    _assert_others_clean(got, clean, bad_view_line=5, bad_plant="p3")


def test_label_garbage_fails_its_row(data, clean, tmp_path):
    (data.parent / "p2_front.txt").write_text("0 0.1 0.2 banana 0.4 0.5 0.6\n")
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p2", "front", pattern="LabelError: ")
    assert "p2_front.txt" in _row(views, "p2", "front")["error"]
    _assert_others_clean(got, clean, bad_view_line=3, bad_plant="p2")


def test_label_out_of_range_coordinates_fail_its_row(data, clean, tmp_path):
    (data.parent / "p4_side.txt").write_text("1 0.1 0.2 1.7 0.2 0.5 0.6\n")
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p4", "side", pattern="outside [0, 1]")
    _assert_others_clean(got, clean, bad_view_line=8, bad_plant="p4")


def test_empty_labels_fail_its_row(data, clean, tmp_path):
    (data.parent / "p1_side.txt").write_text("")
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p1", "side", pattern="label file is empty")
    _assert_others_clean(got, clean, bad_view_line=2, bad_plant="p1")


def test_blank_labels_cell_fails_its_row(data, clean, tmp_path):
    manifest = bh.read_manifest(data)
    manifest.loc[2, "labels"] = ""  # p2 front
    bh.write_manifest(manifest, data)
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p2", "front", pattern="labels column is blank; --masks labels needs a label file")
    _assert_others_clean(got, clean, bad_view_line=3, bad_plant="p2")


def test_all_zero_depth_fails_its_row(data, clean, tmp_path):
    cv2.imwrite(str(data.parent / "p3_front_depth.png"), np.zeros((bh.HEIGHT, bh.WIDTH), np.uint16))
    views, plants, got = _run(data, tmp_path)
    _assert_failed(views, plants, "p3", "front", pattern="depth image is all zero")
    _assert_others_clean(got, clean, bad_view_line=5, bad_plant="p3")


def test_duplicate_row_fails_the_later_row(data, clean, tmp_path):
    manifest = bh.read_manifest(data)
    bh.write_manifest(pd.concat([manifest, manifest.iloc[[0]]], ignore_index=True), data)
    views, plants, got = _run(data, tmp_path)
    assert len(views) == 9
    last = views.iloc[-1]
    assert (last["plant_id"], last["view"], last["status"]) == ("p1", "front", "failed")
    assert "duplicate (plant_id, view) = (p1, front); first at row 1" in last["error"]
    assert got["views"][:-1] == clean["views"]
    assert got["plants"] == clean["plants"]


def test_unknown_view_fails_its_row(data, clean, tmp_path):
    manifest = bh.read_manifest(data)
    manifest.loc[7, "view"] = "top"  # p4 side
    bh.write_manifest(manifest, data)
    views, plants, got = _run(data, tmp_path)
    row = views.iloc[7]
    assert (row["plant_id"], row["view"], row["status"]) == ("p4", "top", "failed")
    assert "view must be one of front, side, got 'top'" in row["error"]
    plant = plants[plants["plant_id"] == "p4"].iloc[0]
    assert plant["status"] == "partial" and "no side view in the manifest" in plant["error"]
    _assert_others_clean(got, clean, bad_view_line=8, bad_plant="p4")


def test_plant_with_one_view_keeps_its_traits(data, clean, tmp_path):
    manifest = bh.read_manifest(data)
    bh.write_manifest(manifest.drop(index=5).reset_index(drop=True), data)  # p3 side gone
    views, plants, got = _run(data, tmp_path)
    assert got["views"] == [ln for i, ln in enumerate(clean["views"]) if i != 6]  # p3 front row unchanged
    plant = plants[plants["plant_id"] == "p3"].iloc[0]
    assert plant["status"] == "partial" and plant["n_views"] == 1
    assert "no side view in the manifest" in plant["error"]
    assert plant["diameter_front_mm"] == _row(views, "p3", "front")["diameter_mm"]
    assert np.isfinite(plant["diameter_mm"])
    assert pd.isna(plant["thickness_mm"]) and pd.isna(plant["diameter_side_mm"])
    assert [ln for ln in got["plants"] if not ln.startswith("p3,")] == [
        ln for ln in clean["plants"] if not ln.startswith("p3,")
    ]


def test_cli_exits_zero_when_rows_fail(data, tmp_path):
    (data.parent / "p2_front_color.png").write_bytes(b"broken")
    result = _cli(data, tmp_path)
    assert result.exit_code == 0, result.stderr
    assert "8 captures (1 failed)" in result.stdout
    views = pd.read_csv(tmp_path / "out" / "views.csv", dtype=str, keep_default_na=False)
    assert list(views["status"]).count("failed") == 1


def test_cli_exits_non_zero_when_nothing_succeeds(data, tmp_path):
    # every colour file broken: the tables are still written, one row per capture, and the exit says so
    for png in data.parent.glob("*_color.png"):
        png.write_bytes(b"broken")
    result = _cli(data, tmp_path)
    assert result.exit_code == 1
    assert "8 captures (8 failed)" in result.stdout and "no capture" in result.stderr
    views = pd.read_csv(tmp_path / "out" / "views.csv", dtype=str, keep_default_na=False)
    assert list(views["status"]) == ["failed"] * 8


# Manifest-level problems: one line on stderr, non-zero exit, no traceback (through the CLI).


def _cli(csv: Path, tmp_path: Path):
    result = CliRunner().invoke(app, ["measure", str(csv), "--out", str(tmp_path / "out"), "--masks", "labels", "-q"])
    return result


@pytest.mark.parametrize("column", ["depth", "view"])
def test_manifest_without_required_column_exits_with_one_line(data, tmp_path, column):
    bh.write_manifest(bh.read_manifest(data).drop(columns=[column]), data)
    result = _cli(data, tmp_path)
    assert result.exit_code != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("sunkit: error: ") and f"missing required column(s) {column}" in lines[0]
    assert "Traceback" not in result.output + result.stderr
    assert not (tmp_path / "out" / "views.csv").exists()


def test_missing_manifest_exits_with_one_line(tmp_path):
    result = _cli(tmp_path / "absent.csv", tmp_path)
    assert result.exit_code != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "absent.csv: samples manifest not found" in lines[0]


def test_unreadable_manifest_exits_with_one_line(tmp_path):
    csv = tmp_path / "samples.csv"
    csv.write_bytes(b"\xff\xfe\x00garbage\x00\x81\n\x00")
    result = _cli(csv, tmp_path)
    assert result.exit_code != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sunkit: error: ")
