"""``sunkit import coco`` and :func:`sunkit.io.labels_to_coco`: COCO polygons and RLE in, the round trip
sunkit labels -> COCO -> sunkit labels, and what an import leaves out being said."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from batch_helpers import write_dataset
from typer.testing import CliRunner

from sunkit.cli import app
from sunkit.errors import LabelError
from sunkit.io import import_coco, labels_to_coco, rasterize_labels, read_coco, read_labels, read_samples
from sunkit.io.coco import MIN_TRACE_IOU, parse_classes

runner = CliRunner()
H, W = 120, 160  # the analytic captures of batch_helpers


@pytest.fixture(scope="module")
def analytic(tmp_path_factory) -> Path:
    """Four analytic plants, front and side, 160 x 120 px; their samples.csv."""
    return write_dataset(tmp_path_factory.mktemp("analytic"))


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory) -> Path:
    """One synthetic plant (fragmented rim band, petals), half-size D435 images; its samples.csv."""
    from sunkit.synth import generate_dataset

    return generate_dataset(tmp_path_factory.mktemp("synth"), n_plants=1, seed=7, camera="d435", image_scale=0.5,
                            progress=False)


def _masks(labels_path: str, height: int, width: int) -> np.ndarray:
    return rasterize_labels(read_labels(labels_path), height, width)  # (2, H, W) bool


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def _write(path: Path, obj: dict) -> Path:
    path.write_text(json.dumps(obj))
    return path


def _import(tmp_path: Path, coco: dict, samples: Path, *extra: str):
    ann = tmp_path / "annotations.json"
    ann.write_text(json.dumps(coco))
    return runner.invoke(app, ["import", "coco", str(ann), "--samples", str(samples), "--out",
                               str(tmp_path / "out"), *extra])


@pytest.mark.parametrize("encoding", ["polygon", "rle"])
@pytest.mark.parametrize("dataset", ["analytic", "synthetic"])
def test_round_trip_through_coco_reproduces_every_instance(tmp_path, request, dataset, encoding):
    samples = request.getfixturevalue(dataset)
    coco = labels_to_coco(samples, encoding=encoding)
    kinds = {type(a["segmentation"]).__name__ for a in coco["annotations"]}
    assert kinds == ({"list"} if encoding == "polygon" else {"dict"})
    res = _import(tmp_path, coco, samples)
    assert res.exit_code == 0, res.output
    before, after = read_samples(samples), read_samples(tmp_path / "out" / "samples.csv")
    assert list(after["color"]) == list(before["color"]) and list(after["depth"]) == list(before["depth"])
    sizes = {im["id"]: (im["height"], im["width"]) for im in coco["images"]}
    n_instances = 0
    for b, a in zip(before.itertuples(), after.itertuples(), strict=True):
        h, w = sizes[b.row]
        mb, ma = _masks(b.labels, h, w), _masks(a.labels, h, w)
        for cls in range(2):
            assert mb[cls].any() == ma[cls].any(), (b.plant_id, b.view, cls)
            if mb[cls].any():
                n_instances += 1
                assert _iou(mb[cls], ma[cls]) >= 0.99, (b.plant_id, b.view, cls, _iou(mb[cls], ma[cls]))
    assert n_instances == len(coco["annotations"]) and n_instances >= 3


def _uncompressed_rle(mask: np.ndarray) -> list[int]:
    """COCO's uncompressed RLE: run lengths over the column-major pixels, starting with a run of 0s."""
    flat = mask.T.ravel().astype(np.int8)
    edges = np.flatnonzero(np.diff(flat)) + 1
    runs = np.diff(np.concatenate([[0], edges, [flat.size]])).tolist()
    return ([0] if flat[0] else []) + runs


def _coco_of(masks: dict[str, np.ndarray], file_name: str, categories=("disc_surface", "disc_edge")) -> dict:
    cats = [{"id": k + 1, "name": n} for k, n in enumerate(categories)]
    ids = {c["name"]: c["id"] for c in cats}
    anns = [{"id": k + 1, "image_id": 1, "category_id": ids[name], "iscrowd": 1,
             "segmentation": {"size": list(m.shape), "counts": _uncompressed_rle(m)}}
            for k, (name, m) in enumerate(masks.items())]
    return {"images": [{"id": 1, "file_name": file_name, "width": W, "height": H}], "annotations": anns,
            "categories": cats}


def test_import_coco_reads_uncompressed_rle(tmp_path, analytic):
    rows = read_samples(analytic)
    disc = np.zeros((H, W), bool)
    disc[20:90, 30:121] = True
    disc[50:60, 121:140] = True  # an L-shaped region: corners the tracing must keep
    res = _import(tmp_path, _coco_of({"disc_surface": disc}, Path(rows.color[0]).name), analytic)
    assert res.exit_code == 0, res.output
    out = read_samples(tmp_path / "out" / "samples.csv")
    got = _masks(out.labels[0], H, W)
    assert _iou(got[0], disc) >= 0.99 and not got[1].any()


def test_import_coco_says_when_a_mask_has_holes(tmp_path, analytic):
    rows = read_samples(analytic)
    yy, xx = np.mgrid[:H, :W]
    r = np.hypot(yy - 60, xx - 80)
    ring = (r < 40) & (r > 25)  # a rim seen from the front: YOLO polygons fill its hole
    res = _import(tmp_path, _coco_of({"disc_edge": ring}, Path(rows.color[0]).name), analytic)
    assert res.exit_code == 0, res.output
    note = next(line for line in res.output.splitlines() if "reproduce the RLE mask with IoU" in line)
    assert "annotations[0]" in note and float(note.split("IoU ")[1].split()[0]) < MIN_TRACE_IOU


def test_import_coco_maps_categories_and_lists_the_unknown_ones(tmp_path, analytic):
    coco = labels_to_coco(analytic)
    coco["categories"] = [{"id": 1, "name": "disc"}, {"id": 2, "name": "rim"}, {"id": 3, "name": "petal"}]
    petal = dict(coco["annotations"][0], id=999, category_id=3)
    coco["annotations"].append(petal)
    res = _import(tmp_path, coco, analytic, "--classes", "disc_surface=disc,disc_edge=rim")
    assert res.exit_code == 0, res.output
    assert "category 'petal' (id 3): 1 annotation(s) not imported" in res.output
    out = read_samples(tmp_path / "out" / "samples.csv")
    classes = {r.view: {i.cls for i in read_labels(r.labels)} for r in out.itertuples() if r.plant_id == "p1"}
    assert classes == {"front": {0}, "side": {1}}


def test_import_coco_without_classes_option_ignores_other_names(tmp_path, analytic):
    coco = labels_to_coco(analytic)
    coco["categories"] = [{"id": 1, "name": "disc"}, {"id": 2, "name": "rim"}]
    res = _import(tmp_path, coco, analytic)
    assert res.exit_code == 2
    assert "no category maps to a sunkit class (categories: 'disc', 'rim')" in res.stderr
    assert not (tmp_path / "out" / "samples.csv").exists()


def test_import_coco_lists_unmatched_images_and_unlabelled_rows(tmp_path, analytic):
    coco = labels_to_coco(analytic)
    dropped = coco["images"].pop(2)  # p2 front: left unlabelled
    coco["annotations"] = [a for a in coco["annotations"] if a["image_id"] != dropped["id"]]
    coco["images"].append({"id": 1000, "file_name": "IMG_0001.jpg", "width": W, "height": H})
    res = _import(tmp_path, coco, analytic)
    assert res.exit_code == 0, res.output
    assert "unmatched image IMG_0001.jpg: no manifest row has a colour image of that name" in res.output
    assert f"row {dropped['id']} (p2_front_color.png): no image in annotations.json; labels left blank" in res.output
    assert "imported 7 label file(s); 1 image(s) unmatched, 1 row(s) unlabelled" in res.output
    out = pd.read_csv(tmp_path / "out" / "samples.csv", dtype=str, keep_default_na=False)
    assert out["labels"].tolist().count("") == 1 and len(out) == 8


def test_import_coco_nothing_matched_is_one_line_and_no_manifest(tmp_path, analytic):
    coco = labels_to_coco(analytic)
    for im in coco["images"]:
        im["file_name"] = "renamed_" + Path(im["file_name"]).name
    res = _import(tmp_path, coco, analytic)
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "none of its 8 image(s) matched a row" in lines[0] and "renamed_p1_front" in lines[0]
    assert not (tmp_path / "out" / "samples.csv").exists()


def test_import_coco_rewrites_paths_relative_to_the_output(tmp_path, analytic):
    coco = labels_to_coco(analytic)
    ann = tmp_path / "a.json"
    ann.write_text(json.dumps(coco))
    out = tmp_path / "deep" / "er" / "labels"
    import_coco(ann, analytic, out)
    raw = pd.read_csv(out / "samples.csv", dtype=str, keep_default_na=False)
    assert all(not Path(p).is_absolute() and p.startswith("../") for p in raw["color"])
    assert all(not Path(p).is_absolute() and "/" not in p for p in raw["labels"])
    assert list(raw.columns[:7]) == ["plant_id", "view", "color", "depth", "intrinsics", "labels", "split"]
    assert raw["site"].tolist() == ["field-a"] * 8  # extra columns carried
    for r in read_samples(out / "samples.csv").itertuples():
        assert all(Path(p).is_file() for p in (r.color, r.depth, r.intrinsics, r.labels))


def test_import_coco_matches_shared_file_names_by_their_folders(tmp_path, analytic):
    # two plants whose colour images are both called "color.png", in folders a/ and b/
    rows = pd.read_csv(analytic, dtype=str, keep_default_na=False).iloc[:2].copy()
    for folder, (i, r) in zip(("a", "b"), rows.iterrows(), strict=True):
        (tmp_path / folder).mkdir()
        for col in ("color", "depth", "intrinsics", "labels"):
            name = "color.png" if col == "color" else Path(r[col]).name
            shutil.copy(analytic.parent / r[col], tmp_path / folder / name)
            rows.loc[i, col] = f"{folder}/{name}"
    manifest = tmp_path / "samples.csv"
    rows.to_csv(manifest, index=False)
    coco = labels_to_coco(manifest)
    assert sorted(im["file_name"] for im in coco["images"]) == ["a/color.png", "b/color.png"]
    result = import_coco(_write(tmp_path / "c.json", coco), manifest, tmp_path / "out")
    assert result.matched == 2 and not result.unmatched_images
    out = read_samples(tmp_path / "out" / "samples.csv")
    assert {i.cls for i in read_labels(out.labels[0])} == {0} and {i.cls for i in read_labels(out.labels[1])} == {1}
    assert len(set(out.labels)) == 2


def test_import_coco_size_mismatch_is_listed(tmp_path, analytic):
    coco = labels_to_coco(analytic)
    coco["images"][0].update(width=320, height=240)
    result = import_coco(_write(tmp_path / "c.json", coco), analytic, tmp_path / "out")
    assert result.matched == 7
    assert any("says 320x240 but" in line and "is 160x120" in line for line in result.unmatched_images)
    assert not any("p1_front_color.png" in line for line in result.unlabelled_rows)


def test_import_coco_refuses_to_overwrite_its_input_manifest(tmp_path, analytic):
    with pytest.raises(LabelError, match="would overwrite this manifest"):
        import_coco(_write(tmp_path / "c.json", labels_to_coco(analytic)), analytic, analytic.parent)


def test_import_coco_malformed_polygon_is_noted_not_fatal(tmp_path, analytic):
    coco = labels_to_coco(analytic)
    coco["annotations"][0]["segmentation"].append([1.0, 2.0, 3.0, 4.0])  # two points: no polygon
    result = import_coco(_write(tmp_path / "c.json", coco), analytic, tmp_path / "out")
    assert result.matched == 8
    assert any("annotations[0]" in n and "at least 3 points" in n for n in result.notes)


def test_read_coco_names_the_bad_entry(tmp_path, analytic):
    coco = labels_to_coco(analytic)
    coco["annotations"][3]["image_id"] = 12345
    with pytest.raises(LabelError, match=r"c\.json, annotations\[3\]: image_id 12345 is not in images"):
        read_coco(_write(tmp_path / "c.json", coco))


def test_labels_to_coco_boxes_and_areas_are_in_pixels(analytic):
    coco = labels_to_coco(analytic)
    rows = read_samples(analytic)
    for ann in coco["annotations"][:2]:
        row = rows[rows.row == ann["image_id"]].iloc[0]
        mask = _masks(row.labels, H, W)[ann["category_id"] - 1]
        ys, xs = np.nonzero(mask)
        assert ann["area"] == mask.sum()
        assert ann["bbox"] == [xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1]


def test_parse_classes_defaults_partial_and_errors():
    assert parse_classes(None) == {"disc_surface": 0, "disc_edge": 1}
    assert parse_classes("disc_edge=rim") == {"disc_surface": 0, "rim": 1}
    assert parse_classes("disc_edge=rim,disc_edge=edge") == {"disc_surface": 0, "rim": 1, "edge": 1}
    with pytest.raises(LabelError, match="unknown sunkit class 'petal'"):
        parse_classes("petal=p")
    with pytest.raises(LabelError, match="expected sunkit_class=COCO_NAME"):
        parse_classes("disc_surface")
