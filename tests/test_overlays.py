"""Quality-control overlays: mask outlines on the colour image, the measured geometry projected onto it,
and ``sunkit segment --save-overlays``."""

import json

import numpy as np
import pandas as pd
import pytest
from PIL import Image
from test_batch_segment import _two_captures
from test_seg_predict import H, W, _predictor, _scene
from typer.testing import CliRunner

from sunkit.batch.segment import segment_samples
from sunkit.cli import app
from sunkit.io import Capture, Intrinsics, LabelInstance, write_capture, write_labels
from sunkit.measure.geometry import Ellipse3D, MeasuredGeometry
from sunkit.plots import (
    MASK_COLORS,
    draw_geometry,
    overlay_masks,
    project_points,
    qc_thumbnail,
    write_overlays,
)
from sunkit.plots.overlays import ON_MODEL_COLOR

INTR = Intrinsics(width=W, height=H, fx=100.0, fy=100.0, cx=64.0, cy=48.0)


def _count(img: np.ndarray, rgb) -> int:
    return int(np.all(img == np.asarray(rgb, np.uint8), axis=2).sum())


def _read(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"))


def test_project_points_pinhole():
    uv = project_points([[100.0, -50.0, 500.0], [0.0, 0.0, -1.0]], INTR)
    assert uv[0].tolist() == pytest.approx([84.0, 38.0]) and np.isnan(uv[1]).all()


def test_overlay_masks_surface_and_edge_in_distinct_colours_with_halo():
    color, gt, _ = _scene()
    out = overlay_masks(color, gt, thickness_px=1)
    assert _count(out, MASK_COLORS[0]) > 50 and _count(out, MASK_COLORS[1]) > 50
    assert _count(out, (20, 20, 20)) > 50  # the dark halo that keeps the outlines visible on any background
    inside = gt[0].copy()
    for _ in range(3):  # well inside the disc the image is untouched
        inside[1:-1, 1:-1] &= inside[:-2, 1:-1] & inside[2:, 1:-1] & inside[1:-1, :-2] & inside[1:-1, 2:]
    assert np.array_equal(out[inside], color[inside])


def test_draw_geometry_projects_the_ellipse_and_outline():
    # a 40 mm circle facing the camera 500 mm away: radius 4 px at fx = 100
    ell = Ellipse3D(np.array([0.0, 0.0, 500.0]), np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0]), 40.0, 40.0)
    ring = ell.points(8)
    geom = MeasuredGeometry(view="front", outline_mm=ring[:1], on_model=np.array([True]), ellipse=ell)
    img = draw_geometry(np.zeros((H, W, 3), np.uint8), geom, INTR, thickness_px=1)
    white = img.min(axis=2) > 200
    assert white[43:54, 59:70].sum() >= 8 and not white[48, 64]  # on the 4 px circle, not at its centre
    assert _count(img[46:51, 66:71], ON_MODEL_COLOR) >= 1  # the outline point at (68, 48)
    assert not img[:30].any()  # nothing far from the circle


def test_qc_thumbnail_crops_around_the_head():
    color = np.zeros((400, 600, 3), np.uint8)
    masks = np.zeros((2, 400, 600), bool)
    masks[0, 100:150, 300:380] = True
    thumb = qc_thumbnail(color, masks=masks, max_side_px=200)
    assert max(thumb.shape[:2]) == 200 and _count(thumb, MASK_COLORS[0]) > 100


def _labelled_manifest(tmp_path):
    color, gt, labels = _scene()
    data = tmp_path / "data"
    data.mkdir()
    rows = []
    for pid in ("p1", "p2"):
        write_capture(Capture(color, np.full((H, W), 500, np.uint16), INTR), data / f"{pid}_c.png",
                      data / f"{pid}_d.png", data / f"{pid}.json")
        write_labels(data / f"{pid}_l.txt", labels if pid == "p1" else [LabelInstance(0, labels[0].polygon)])
        rows.append({"plant_id": pid, "view": "front", "color": f"{pid}_c.png", "depth": f"{pid}_d.png",
                     "intrinsics": f"{pid}.json", "labels": f"{pid}_l.txt"})
    rows.append({"plant_id": "p3", "view": "front", "color": "p1_c.png", "depth": "p1_d.png",
                 "intrinsics": "p1.json", "labels": ""})
    pd.DataFrame(rows).to_csv(data / "samples.csv", index=False)
    return data / "samples.csv"


def test_write_overlays_one_png_per_labelled_capture(tmp_path):
    written = write_overlays(_labelled_manifest(tmp_path), tmp_path / "ov")
    assert [p.name if p else None for p in written] == ["p1_l.png", "p2_l.png", None]
    one, two = _read(written[0]), _read(written[1])
    assert one.shape == (H, W, 3)
    below_legend = slice(48, None)  # the legend (plant, view, a swatch per class) is in the top-left corner
    assert _count(one[below_legend], MASK_COLORS[0]) > 20 and _count(one[below_legend], MASK_COLORS[1]) > 20
    assert _count(two[below_legend], MASK_COLORS[1]) == 0  # p2 has no disc edge


def test_segment_save_overlays_writes_outlines_and_drops_stale_pngs(tmp_path):
    csv = _two_captures(tmp_path)
    pred, _, _ = _predictor()
    out = tmp_path / "seg"
    (out / "overlays").mkdir(parents=True)
    (out / "overlays" / "old.png").write_bytes(b"stale")
    segment_samples(csv, out, predictor=pred, progress=False, save_overlays=True)
    pngs = sorted(p.name for p in (out / "overlays").glob("*.png"))
    assert pngs == ["p1_c.png", "p2_c.png"]  # named like the label files; the stale one is gone
    img = _read(out / "overlays" / "p1_c.png")
    assert _count(img, MASK_COLORS[0]) > 30 and _count(img, MASK_COLORS[1]) > 30
    assert json.loads((out / "provenance.json").read_text())["extra"]["overlays"] == 2


def test_segment_without_the_flag_writes_no_overlays(tmp_path):
    pred, _, _ = _predictor()
    segment_samples(_two_captures(tmp_path), tmp_path / "seg", predictor=pred, progress=False)
    assert not (tmp_path / "seg" / "overlays").exists()


def test_cli_segment_has_save_overlays_flag():
    res = CliRunner().invoke(app, ["segment", "--help"])
    assert res.exit_code == 0 and "--save-overlays" in res.output
