"""report.html as a person reads it: the run header, human tables, flags and withheld values, capture
thumbnails, and figures whose axes and order make sense."""

import json
import re

import numpy as np
import pandas as pd
import pytest

from sunkit.batch import run_measure
from sunkit.evaluation import evaluate_run
from sunkit.report import agreement_figures, write_report
from sunkit.stats import metrics_table, pairs_table
from sunkit.synth import generate_dataset


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Two synthetic plants measured from their label masks, and the evaluation's report."""
    base = tmp_path_factory.mktemp("report_qc")
    data = generate_dataset(base / "data", n_plants=2, seed=3, image_scale=0.5, progress=False).parent
    out = base / "measure"
    run_measure(data / "samples.csv", out, masks="labels", progress=False)
    evaluate_run(out / "plants.csv", data / "measurements.csv", out, n_boot=20)
    return data, out, (out / "report.html").read_text(encoding="utf-8")


def _section(text: str, heading: str) -> str:
    start = text.index(f"<h2>{heading}</h2>")
    end = text.find("<h2>", start + 1)
    return text[start:end if end > 0 else None]


def _header_cells(table_html: str) -> list[str]:
    head = table_html[table_html.index("<thead>"):table_html.index("</thead>")]
    return [re.sub("<[^>]+>", "", c) for c in re.findall(r"<th[^>]*>(.*?)</th>", head)]


def test_report_run_header_names_masks_config_and_manifest(run):
    data, out, text = run
    head = _section(text, "The run")
    prov = json.loads((out / "provenance.json").read_text())
    sha = next(iter(prov["inputs"]["manifest"].values()))
    assert "labels: the manifest's label polygons" in head
    assert "surface quadric" in head and "thickness method planes" in head and sha[:12] in head
    assert head.count("<tr><th>") >= 5 and "all " in head and "settings" in head  # the full config, folded


def test_report_model_run_header_names_weights_and_their_sha256(tmp_path):
    pairs = pairs_table(pd.DataFrame({"plant_id": ["a", "b"], "diameter_mm": [200.0, 180.0],
                                      "thickness_mm": [30.0, 25.0]}),
                        pd.DataFrame({"plant_id": ["a", "b"], "diameter_mm": [201.0, 182.0],
                                      "thickness_mm": [31.0, 24.0]}))
    (tmp_path / "run").mkdir()
    sha = "97f58fc88a7a339b6edf16ced57f32589fe6322633e82b79206f3bea82e6f20c"
    (tmp_path / "run" / "provenance.json").write_text(json.dumps({
        "parameters": {"masks": "model", "fuse": "front", "measure_config": {"boundary": "contour"},
                       "predict_config": {"backend": "onnx", "flip_tta": True, "mask_threshold": [0.5, 0.6]}},
        "weights": {"path": "/x/sunkit/weights/mbla-yolo.pt", "sha256": sha}}))
    text = write_report(tmp_path / "r.html", pairs=pairs, metrics=metrics_table(pairs, n_boot=0),
                        run_dir=tmp_path / "run").read_text()
    head = _section(text, "The run")
    assert "mbla-yolo.pt" in head and sha[:12] in head and sha[:13] not in head
    assert "flip TTA on" in head and "mask thresholds 0.5 / 0.6" in head


def test_report_metrics_table_human_columns_rounded(run):
    _, _, text = run
    table = _section(text, "Agreement with the manual reference")
    cells = _header_cells(table)
    assert cells[:4] == ["Trait", "Interval (mm)", "n", "R²"] and "MAE (mm)" in cells and "MAPE (%)" in cells
    assert len(cells) <= 11 and not any("_" in c for c in cells)  # no snake_case, no 17 columns
    numbers = re.findall(r"<td>(-?\d+\.\d+)", table)
    assert numbers and all(len(n.split(".")[1]) <= 3 for n in numbers)


def test_report_plant_table_values_flags_and_withheld(run):
    _, out, text = run
    table = _section(text, "Plants")
    cells = _header_cells(table)
    for name in ("Plant", "Status", "Diameter (mm)", "Thickness (mm)", "± u (mm)", "Flags", "Withheld because"):
        assert name in cells
    plants = pd.read_csv(out / "plants.csv", dtype={"plant_id": str})
    for r in plants.itertuples():
        assert f"<td>{r.diameter_mm:.2f}</td>" in table and f"<td>{r.diameter_u_mm:.2f}</td>" in table


def test_report_lists_withheld_reason_and_flag_meaning(tmp_path):
    plants = pd.DataFrame({"plant_id": ["a", "b"], "diameter_mm": [200.0, np.nan], "thickness_mm": [np.nan, np.nan],
                           "diameter_u_mm": [0.5, np.nan], "thickness_u_mm": [np.nan, np.nan],
                           "flags": ["side:thickness_withheld_boundary_hidden;side:axis_from_band", ""],
                           "status": ["ok", "failed"],
                           "error": ["", "front view failed (no depth in the mask); side view failed (x)"]})
    ref = pd.DataFrame({"plant_id": ["a", "b"], "diameter_mm": [201.0, 180.0], "thickness_mm": [30.0, 25.0]})
    pairs = pairs_table(plants, ref)
    text = write_report(tmp_path / "r.html", pairs=pairs, metrics=metrics_table(pairs, n_boot=0),
                        plants=plants).read_text()
    table = _section(text, "Plants")
    assert "thickness: one boundary of the band is hidden along the whole band" in table
    assert "diameter: front view failed (no depth in the mask)" in table and 'class="fail"' in table
    assert "side: axis from band" in table and "head axis found from the rim band alone" in table


def test_report_thumbnails_of_every_view_with_outlines(run):
    _, _, text = run
    qc = _section(text, "Captures to look at first")
    imgs = re.findall(r'<img alt="([^"]+)" src="data:image/png;base64,', qc)
    assert sorted(imgs) == ["p0001 front", "p0001 side", "p0002 front", "p0002 side"]
    assert "mask outlines: label polygons; measured outline and fit" in qc


def test_report_renders_offline_with_plotly_once(run):
    _, _, text = run
    assert text.count("plotly.js v") == 1 and re.search(r"<script[^>]*\ssrc=", text) is None
    assert re.search(r"""<(img|link)[^>]*\s(src|href)=["']https?:""", text) is None


def test_report_without_run_folder_still_writes_tables(tmp_path):
    ref = pd.DataFrame({"plant_id": ["a", "b", "c"], "diameter_mm": [160.0, 200.0, 240.0],
                        "thickness_mm": [25.0, 30.0, 45.0]})
    pairs = pairs_table(ref.assign(diameter_mm=ref["diameter_mm"] + 1), ref)
    text = write_report(tmp_path / "r.html", pairs=pairs, metrics=metrics_table(pairs, n_boot=0),
                        run_dir=tmp_path / "nothing-here").read_text()
    assert "<h2>The run</h2>" not in text and "Captures to look at first" not in text
    assert "Agreement with the manual reference" in text


def test_agreement_figures_intervals_in_size_order_and_1to1_ranges_span_the_data():
    ids = [f"P{i}" for i in range(6)]
    meas = np.array([230.0, 200.0, 150.0, 240.0, 180.0, 160.0])  # first appearance: >220, 170-220, <170
    ref = pd.DataFrame({"plant_id": ids, "diameter_mm": meas, "thickness_mm": np.full(6, 30.0)})
    pairs = pairs_table(ref.assign(diameter_mm=meas + np.array([1, -2, 3, -1, 2, 0.5])), ref)
    figs = agreement_figures(pairs)
    boxes = figs["diameter-intervals"]
    assert [t.name for t in boxes.data] == ["<170", "170-220", ">220"]
    assert list(boxes.layout.xaxis.categoryarray) == ["<170", "170-220", ">220"]
    pvm = figs["diameter-pred-vs-meas"]
    assert [t.name for t in pvm.data][:3] == ["<170", "170-220", ">220"]
    lo, hi = pvm.layout.xaxis.range
    assert 140.0 < lo < 150.0 and 241.0 < hi < 252.0  # the data with a 5 % margin, not -100..450
    assert pvm.layout.xaxis.constrain == "domain" and pvm.layout.yaxis.scaleanchor == "x"


def test_thumbnails_of_a_model_run_use_its_overlay_pngs(run, tmp_path):
    import shutil

    from sunkit.io import rasterize_labels, read_color, read_labels, read_samples
    from sunkit.plots import MASK_COLORS, run_thumbnails, write_overlay

    data, out, _ = run
    copy = tmp_path / "model_run"
    shutil.copytree(out, copy)
    prov = json.loads((copy / "provenance.json").read_text())
    prov["parameters"]["masks"] = "model"  # a run on model masks stores no masks
    (copy / "provenance.json").write_text(json.dumps(prov))
    row = read_samples(data / "samples.csv").iloc[0]
    color = read_color(row["color"])
    write_overlay(color, rasterize_labels(read_labels(row["labels"]), *color.shape[:2]), copy / "overlays" / "1.png")
    thumbs = run_thumbnails(copy, ["p0001"])["p0001"]
    assert [t.view for t in thumbs] == ["front", "side"]
    assert thumbs[0].note.startswith("mask outlines: overlays/1.png")
    assert thumbs[1].note.startswith("no mask outline")

    def near_cyan(img):  # the PNG is resampled into the thumbnail: close to the colour, not equal
        return int((np.abs(img.astype(int) - np.asarray(MASK_COLORS[0])).max(axis=2) < 50).sum())

    assert near_cyan(thumbs[0].image) > 20 and near_cyan(thumbs[1].image) == 0


def test_a_model_run_stores_the_models_mask_outlines_and_its_thumbnails_draw_them(run, tmp_path):
    from sunkit.plots import MASK_COLORS, run_thumbnails

    data, _, _ = run
    out = tmp_path / "model"
    run_measure(data / "samples.csv", out, masks="model", progress=False)
    docs = [json.loads(p.read_text()) for p in sorted((out / "geometry").glob("*.json"))]
    assert docs, "the model run measured no view"
    assert all(set(d["mask_outlines"]) == {"disc_surface", "disc_edge"} for d in docs)
    assert all(d["mask_outlines"]["disc_surface"] for d in docs if d["record"]["view"] == "front")
    pid = docs[0]["record"]["plant_id"]
    thumbs = run_thumbnails(out, [pid])[pid]
    drawn = [t for t in thumbs if t.note.startswith("mask outlines: the model's masks")]
    assert drawn
    near_cyan = [int((np.abs(t.image.astype(int) - np.asarray(MASK_COLORS[0])).max(axis=2) < 50).sum()) for t in drawn]
    assert max(near_cyan) > 20
    # a label-mask run stores none: its thumbnails outline the label polygons instead
    assert all("mask_outlines" not in json.loads(p.read_text()) for p in (run[1] / "geometry").glob("*.json"))


def test_report_without_errors_pictures_the_flagged_plants(run, tmp_path):
    _, out, _ = run
    plants = pd.read_csv(out / "plants.csv", dtype={"plant_id": str}).assign(flags=["", "side:axis_from_band"])
    no_ref = plants[["plant_id"]].assign(diameter_mm=np.nan, thickness_mm=np.nan)
    pairs = pairs_table(plants, no_ref)
    text = write_report(tmp_path / "r.html", pairs=pairs, metrics=metrics_table(pairs, n_boot=0), plants=plants,
                        run_dir=out).read_text()
    qc = _section(text, "Captures to look at first")
    assert "flagged or failed plants" in qc
    assert sorted(re.findall(r'<img alt="([^"]+)"', qc)) == ["p0002 front", "p0002 side"]
