"""One capture: label or model masks, the per-process predictor, and failures that stay in their row."""

from __future__ import annotations

import dataclasses
import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import sunkit.batch.capture as capture
from sunkit.batch import masks_from_labels, read_shards, run_measure
from sunkit.batch.capture import MeasureTask, measure_capture, measure_task
from sunkit.errors import MeasurementError, ValidationError
from sunkit.measure import MeasureConfig
from sunkit.provenance import hash_file

sys.path.insert(0, str(Path(__file__).parent))
import batch_helpers as bh  # noqa: E402
from batch_helpers import clean_run, dataset  # noqa: E402, F401  (fixtures)


def _files(dataset: Path, stem: str) -> tuple[Path, Path, Path, Path]:
    d = dataset.parent
    return d / f"{stem}_color.png", d / f"{stem}_depth.png", d / f"{stem}.json", d / f"{stem}.txt"


def test_masks_from_labels_gives_both_classes(dataset):
    masks = masks_from_labels(_files(dataset, "p1_front")[3], bh.HEIGHT, bh.WIDTH)
    assert masks.shape == (2, bh.HEIGHT, bh.WIDTH) and masks.dtype == bool
    assert masks[0].any() and not masks[1].any()


def test_masks_from_labels_empty_file_raises(tmp_path):
    empty = tmp_path / "empty.txt"
    empty.write_text("")
    with pytest.raises(MeasurementError, match="empty"):
        masks_from_labels(empty, bh.HEIGHT, bh.WIDTH)


def test_measure_capture_from_labels(dataset):
    color, depth, intr, labels = _files(dataset, "p1_front")
    view = measure_capture(color, depth, intr, labels, plant_id="p1", view="front", masks="labels")
    assert view.ok and view.plant_id == "p1" and abs(view.diameter_mm - 90.0) < 5.0


def test_measure_capture_labels_without_label_file_raises(dataset):
    color, depth, intr, _ = _files(dataset, "p1_front")
    with pytest.raises(ValidationError, match="labels column is blank"):
        measure_capture(color, depth, intr, None, plant_id="p1", view="front", masks="labels")
    with pytest.raises(ValidationError, match="masks must be one of"):
        measure_capture(color, depth, intr, None, plant_id="p1", view="front", masks="oracle")


def _task(dataset: Path, stem: str, **changes) -> MeasureTask:
    color, depth, intr, labels = (str(p) for p in _files(dataset, stem))
    task = MeasureTask(
        row=2, plant_id="p1", view="front", color=color, depth=depth, intrinsics=intr, labels=labels,
        masks="labels", weights=None, config=MeasureConfig(), polygons=False, fingerprint="f" * 64,
    )
    return dataclasses.replace(task, **changes)


def test_measure_task_gives_the_shard_payload(dataset):
    payload = measure_task(_task(dataset, "p1_front"))
    assert list(payload) == ["schema", "fingerprint", "row", "plant_id", "view", "record", "traceback", "geometry"]
    assert payload["record"]["status"] == "ok" and payload["traceback"] is None
    assert payload["geometry"]["view"] == "front"  # what the view fitted (MeasuredGeometry.to_dict())
    json.dumps(payload)  # plain JSON


def test_measure_task_fails_a_missing_file_by_its_error_class(dataset, tmp_path):
    payload = measure_task(_task(dataset, "p1_front", depth=str(tmp_path / "absent.png")))
    record = payload["record"]
    assert record["status"] == "failed" and record["error"].startswith("DataFileError: ")
    assert payload["traceback"] is None


def test_run_measure_unexpected_error_fails_only_its_row(clean_run, dataset, tmp_path, monkeypatch):
    import sunkit.measure

    real = sunkit.measure.measure_view

    def buggy(capture, masks, **kwargs):
        if capture.plant_id == "p3" and kwargs["view"] == "side":
            raise TypeError("a bug")
        return real(capture, masks, **kwargs)

    monkeypatch.setattr(sunkit.measure, "measure_view", buggy)
    views, _ = run_measure(dataset, tmp_path, masks="labels", progress=False)
    bad = views[(views["plant_id"] == "p3") & (views["view"] == "side")].iloc[0]
    assert bad["status"] == "failed"
    assert bad["error"] == "unexpected TypeError: a bug"
    shard = next(s for s in read_shards(tmp_path).values() if s["plant_id"] == "p3" and s["view"] == "side")
    assert "TypeError: a bug" in shard["traceback"]
    clean = (clean_run / "views.csv").read_text().splitlines()
    got = (tmp_path / "views.csv").read_text().splitlines()
    assert [line for i, line in enumerate(got) if i != 6] == [line for i, line in enumerate(clean) if i != 6]


class _ColourPredictor:
    """Stands in for the segmentation model: the analytic scenes paint each class its own colour."""

    loads: list = []

    def __init__(self, weights, config=None, *, device="cpu"):
        self.loads.append(weights)

    def predict(self, color, *, view=None):
        disc = np.all(color == (110, 70, 20), axis=-1)
        band = np.all(color == (150, 140, 60), axis=-1)
        return types.SimpleNamespace(masks=np.stack([disc, band]))


def test_run_measure_model_masks_load_once_and_hash_weights(dataset, tmp_path, monkeypatch):
    predict = pytest.importorskip("sunkit.seg.predict")
    monkeypatch.setattr(predict, "load_predictor", _ColourPredictor)
    monkeypatch.setattr(_ColourPredictor, "loads", [])
    monkeypatch.setattr(capture, "_PREDICTORS", {})
    weights = tmp_path / "model.pt"
    weights.write_bytes(b"not really weights")
    out = tmp_path / "out"
    views, plants = run_measure(dataset, out, progress=False, masks="model", weights=weights)
    assert _ColourPredictor.loads == [str(weights)]  # once per process, not once per capture
    assert (views["status"] == "ok").all(), views["error"].tolist()
    assert (plants["status"] == "ok").all()
    record = json.loads((out / "provenance.json").read_text())
    assert record["weights"] == {"path": str(weights), "sha256": hash_file(weights)}
    assert record["parameters"]["masks"] == "model"
    calls = []
    real = capture._capture_masks
    monkeypatch.setattr(capture, "_capture_masks", lambda *a, **k: calls.append(1) or real(*a, **k))
    weights.write_bytes(b"retrained weights")  # other weights: nothing can be reused on resume
    run_measure(dataset, out, progress=False, masks="model", weights=weights, resume=True)
    assert len(calls) == 8


def test_measure_capture_model_masks_of_the_wrong_shape_raise(dataset, monkeypatch):
    class _Small:
        def predict(self, color, *, view=None):
            return types.SimpleNamespace(masks=np.zeros((2, 4, 4), bool))

    monkeypatch.setattr(capture, "_predictor", lambda weights, predict=None, device="cpu": _Small())
    color, depth, intr, _ = _files(dataset, "p1_front")
    with pytest.raises(MeasurementError, match="model masks have shape"):
        measure_capture(color, depth, intr, plant_id="p1", view="front", masks="model", weights="w.pt")


def test_the_plant_level_second_opinion_is_not_part_of_a_captures_fingerprint(dataset, tmp_path, monkeypatch):
    from sunkit.batch import rechoose
    from sunkit.seg.predict_config import PredictConfig

    predict = pytest.importorskip("sunkit.seg.predict")
    monkeypatch.setattr(predict, "load_predictor", _ColourPredictor)
    monkeypatch.setattr(capture, "_PREDICTORS", {})
    weights = tmp_path / "model.pt"
    weights.write_bytes(b"not really weights")
    out = tmp_path / "out"
    run_measure(dataset, out, progress=False, masks="model", weights=weights,
                predict=PredictConfig(rechoose_ambiguous=False, rechoose_ambiguous_side=False, resolve_indistinct=False))
    seen = []
    monkeypatch.setattr(rechoose, "rechoose_ambiguous",
                        lambda out, manifest, full, *a, **k: seen.append(k.get("view", "front")) or full)
    monkeypatch.setattr(rechoose, "resolve_indistinct", lambda out, manifest, full, *a, **k: seen.append("i") or full)
    calls = []
    real = capture._capture_masks
    monkeypatch.setattr(capture, "_capture_masks", lambda *a, **k: calls.append(1) or real(*a, **k))
    run_measure(dataset, out, progress=False, masks="model", weights=weights, resume=True,
                predict=PredictConfig(rechoose_ambiguous=True, rechoose_ambiguous_side=True, resolve_indistinct=True))
    assert calls == [] and seen == ["i", "front", "side"]  # every capture reused; the plant-level steps ran, in order
    record = json.loads((out / "provenance.json").read_text())
    assert record["parameters"]["predict_config"]["rechoose_ambiguous"] is True
    assert record["parameters"]["predict_config"]["resolve_indistinct"] is True
