"""sunkit.seg.refine: the second-stage disc-edge refiner, its place in the predictor, its training
data (cache) and its training, and the ``sunkit refine`` commands."""

import numpy as np
import pandas as pd
import pytest
import torch
from test_seg_zoom import REFERENCE, ContentModel, _iou, _thin_rim_scene

from sunkit.errors import ModelError, ValidationError
from sunkit.seg.predict import Predictor
from sunkit.seg.refine import (
    EDGE,
    SURFACE,
    EdgeRefiner,
    build_cache,
    load_refiner,
    refiner_input,
    save_refiner,
    train_refiner,
)
from sunkit.seg.weights import DEFAULT_WEIGHTS


def test_predict_crop_probabilities_threshold_to_the_masks():
    color, _, _ = _thin_rim_scene()
    for flip in (False, True):
        pred = Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True, flip_tta=flip, mask_threshold=(0.5, 0.6)))
        cp = pred.predict_crop(color)
        assert cp.crop.shape[:2] == cp.probs[SURFACE].shape == cp.probs[EDGE].shape
        for cls, thr in ((SURFACE, 0.5), (EDGE, 0.6)):
            assert np.array_equal(cp.probs[cls] > thr, cp.result.masks[cls])
        # the same crop result, placed back into the image, is what predict returns
        full = pred.predict(color)
        x0, y0 = cp.origin
        s = cp.crop.shape[0]
        assert np.array_equal(full.masks[EDGE][y0:y0 + s, x0:x0 + s], cp.result.masks[EDGE])
    assert Predictor(ContentModel(), REFERENCE.replace(imgsz=128)).predict_crop(color) is None  # no zoom, no crop
    assert Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True)).predict_crop(np.zeros_like(color)) is None


def test_untrained_refiner_keeps_the_model_mask():
    # the last layer starts at zero: output = logit of the model's edge probability
    ref = EdgeRefiner(width=4, size=64)
    crop = np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    p = np.zeros((64, 64), np.float32)
    p[20:30, 5:60] = 0.9
    p[30:33, 5:60] = 0.3
    logits = ref.refine_logits(crop, {EDGE: p})
    assert np.array_equal(logits > 0, p > 0.5)
    assert ref.refine_logits(crop, {SURFACE: p}) is None  # no edge found: nothing to refine
    color, _, _ = _thin_rim_scene()
    base = Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True)).predict(color)
    with_ref = Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True), refiner=EdgeRefiner(width=4, size=112)).predict(color)
    assert np.array_equal(with_ref.masks[SURFACE], base.masks[SURFACE])  # only the edge is touched
    assert _iou(with_ref.masks[EDGE], base.masks[EDGE]) > 0.9  # the 8 px band resized to 112 px and back
    assert with_ref.scores.tolist() == base.scores.tolist()


def test_refiner_replaces_the_edge_mask_and_its_box():
    class Shift(EdgeRefiner):
        """Moves the edge probabilities 6 px up (a stand-in for a learned correction)."""

        def forward(self, x):
            return torch.logit(torch.roll(x[:, 4:5], -6, dims=2).clamp(1e-4, 1 - 1e-4))

    color, _, _ = _thin_rim_scene()
    base = Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True)).predict(color)
    moved = Predictor(ContentModel(), REFERENCE.replace(imgsz=128, zoom=True), refiner=Shift(width=4, size=64)).predict(color)
    rows_b = np.flatnonzero(base.masks[EDGE].any(1))
    rows_m = np.flatnonzero(moved.masks[EDGE].any(1))
    # the crop is 112 px for 64 refiner px: 6 px there are 10.5 px here
    assert -13 <= rows_m.mean() - rows_b.mean() <= -8
    box = moved.boxes[moved.classes == EDGE][0]
    assert box[1] == rows_m[0] and box[3] == rows_m[-1] + 1


def test_refiner_needs_zoom_and_checks_its_settings():
    with pytest.raises(ValidationError, match="zoom"):
        Predictor(ContentModel(), REFERENCE.replace(imgsz=128), refiner=EdgeRefiner(width=4, size=64))
    with pytest.raises(ValidationError, match="size"):
        EdgeRefiner(size=50)
    with pytest.raises(ValidationError, match="threshold"):
        EdgeRefiner(threshold=1.0)
    with pytest.raises(ValidationError, match="crop"):
        refiner_input(np.zeros((8, 8)), {}, 32)


def test_refiner_weights_round_trip_and_bad_files(tmp_path):
    torch.manual_seed(0)
    ref = EdgeRefiner(width=4, size=32, threshold=0.4)
    for prm in ref.parameters():
        prm.data.normal_()
    path = save_refiner(ref, tmp_path / "r.pt", meta={"note": "x"})
    back = load_refiner(path)
    assert (back.width, back.size, back.threshold) == (4, 32, 0.4) and back.meta == {"note": "x"}
    x = torch.rand(2, 5, 32, 32)
    ref.eval()
    with torch.inference_mode():
        assert torch.equal(ref(x), back(x))
    with pytest.raises(ModelError, match="not found"):
        load_refiner(tmp_path / "missing.pt")
    torch.save({"kind": "something else"}, tmp_path / "other.pt")
    with pytest.raises(ModelError, match="not a sunkit edge refiner"):
        load_refiner(tmp_path / "other.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(ModelError, match="cannot read"):
        load_refiner(tmp_path / "junk.pt")


def _shifted_band_cache(path, n=32, size=32, seed=0):
    """Crops with a bright band whose model probability sits 3 px too high: a systematic error the
    refiner can see in the image and learn to correct."""
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 5, size, size), np.uint8)
    y = np.zeros((n, 2, size, size), np.uint8)
    for i in range(n):
        top = int(rng.integers(6, 18))
        x[i, :3] = rng.integers(0, 60, (3, size, size))
        x[i, 1, top:top + 6] = 220
        x[i, 4, top - 3:top + 3] = 230
        y[i, 1, top:top + 6] = 255
    np.savez(path, x=x, y=y, plant_id=np.array([f"p{i:03d}" for i in range(n)]), view=np.array(["side"] * n),
             crop_px=np.full(n, size), weights="none")
    return path


def test_train_refiner_learns_a_systematic_correction(tmp_path):
    cache = _shifted_band_cache(tmp_path / "c.npz")
    last = train_refiner(cache, tmp_path / "r.pt", epochs=30, batch=8, lr=1e-2, width=8, val_fraction=0.25,
                         seed=0, log=tmp_path / "log.jsonl")
    assert last["val_iou_model"] == pytest.approx(1 / 3, abs=0.01)  # 3 of 6 rows overlap: 3 / 9
    assert last["val_iou_refined"] > last["val_iou_model"] + 0.3
    assert len((tmp_path / "log.jsonl").read_text().splitlines()) == 30
    assert load_refiner(tmp_path / "r.pt").meta["epochs"] == 30


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="shipped weights not present")
def test_build_cache_on_synthetic_scenes_keeps_going_past_a_bad_row(tmp_path):
    from sunkit.synth import generate_dataset

    generate_dataset(tmp_path / "scenes", n_plants=2, seed=7, camera="d435", progress=False)
    scenes = tmp_path / "scenes" / "samples.csv"
    df = pd.read_csv(scenes, dtype={"plant_id": str})
    for col in ("color", "depth", "intrinsics", "labels"):
        df[col] = [str((scenes.parent / v).resolve()) for v in df[col]]
    df = df.iloc[:4].copy()
    df.loc[df.index[0], "labels"] = str(tmp_path / "missing_labels.txt")
    df.to_csv(tmp_path / "samples.csv", index=False)
    from sunkit.seg.predict import load_predictor

    out = build_cache(tmp_path / "samples.csv", tmp_path / "cache.npz", load_predictor(DEFAULT_WEIGHTS),
                      weights=DEFAULT_WEIGHTS, size=64, progress=False)
    d = np.load(out)
    assert d["x"].shape == (3, 5, 64, 64) and d["y"].shape == (3, 2, 64, 64)  # row 0 skipped, 3 kept
    assert list(d["plant_id"]) == list(df["plant_id"].iloc[1:])
    side = d["view"] == "side"
    assert side.any()
    for xi, yi in zip(d["x"][side], d["y"][side], strict=True):
        model, label = xi[4] > 153, yi[1] > 127  # the shipped model's edge against the labels
        assert label.any() and _iou(model, label) > 0.3


def test_auto_refiner_only_with_the_weights_it_was_trained_on(tmp_path, monkeypatch):
    import sunkit.seg.predict as predict
    from sunkit.provenance import hash_file
    from sunkit.seg.model import build_model
    from sunkit.seg.predict_config import PredictConfig
    from sunkit.seg.weights import save_weights

    w1, w2 = tmp_path / "w1.pt", tmp_path / "w2.pt"
    for i, w in enumerate((w1, w2)):
        torch.manual_seed(i)
        save_weights(build_model("mbla-yolo", num_classes=2).state_dict(), w,
                     meta={"variant": "mbla-yolo", "num_classes": 2, "class_names": ["disc_surface", "disc_edge"],
                           "imgsz": 64, "classes": [0, 1], "zoom": 0.5})
    ref = tmp_path / "edge-refiner.pt"
    save_refiner(EdgeRefiner(width=4, size=32), ref, meta={"weights_sha256": hash_file(w1)})
    monkeypatch.setattr(predict, "DEFAULT_REFINER", ref)
    assert predict.load_predictor(w1).refiner.source == str(ref)
    assert predict.load_predictor(w2).refiner is None  # trained on other weights: not used
    assert predict.load_predictor(w1, PredictConfig(refiner=None)).refiner is None
    assert predict.load_predictor(w1, PredictConfig(zoom=False)).refiner is None  # the refiner works on the zoom crop
    assert predict.load_predictor(w2, PredictConfig(refiner=ref)).refiner is not None  # asked for explicitly
    monkeypatch.setattr(predict, "DEFAULT_REFINER", tmp_path / "absent.pt")
    assert predict.load_predictor(w1).refiner is None


def test_refiner_loss_by_hand():
    from sunkit.seg.refine.training import _loss

    t = torch.zeros(2, 1, 4, 4)
    t[0, 0, :2] = 1.0  # 8 edge pixels in the first crop, none in the second
    z = torch.zeros_like(t)  # p = 0.5 everywhere
    bce = float(np.log(2))
    batch = 1 - (2 * 0.5 * 8 + 1) / (0.5 * 32 + 8 + 1)
    per_crop = ((1 - (2 * 0.5 * 8 + 1) / (0.5 * 16 + 8 + 1)) + (1 - 1 / (0.5 * 16 + 1))) / 2
    assert float(_loss(z, t)) == pytest.approx(bce + 0.5 * batch, rel=1e-6)
    assert float(_loss(z, t, dice="sample")) == pytest.approx(bce + 0.5 * per_crop, rel=1e-6)
    with pytest.raises(ValidationError, match="dice"):
        _loss(z, t, dice="bogus")


def test_refiner_tversky_weights_false_positives():
    from sunkit.seg.refine.training import _loss

    t = torch.zeros(1, 1, 4, 4)
    t[0, 0, :2] = 1.0  # 8 positives, 8 negatives
    z = torch.zeros_like(t)  # p = 0.5: TP 4, FP 4, FN 4
    bce = float(np.log(2))
    tversky = 1 - (4 + 0.5) / (4 + 0.75 * 4 + 0.25 * 4 + 0.5)
    assert float(_loss(z, t, fp_weight=0.75)) == pytest.approx(bce + 0.5 * tversky, rel=1e-6)
    # an over-reaching mask costs more than an equally wrong under-reaching one when FP weigh more
    over, under = torch.full_like(t, -6.0), torch.full_like(t, -6.0)
    over[0, 0, :3] = 6.0  # 8 TP + 4 FP
    under[0, 0, :1] = 6.0  # 4 TP + 4 FN
    assert float(_loss(over, t, fp_weight=0.75)) > float(_loss(under, t, fp_weight=0.75))
    assert float(_loss(over, t, fp_weight=0.25)) < float(_loss(under, t, fp_weight=0.25))
    with pytest.raises(ValidationError, match="fp_weight"):
        _loss(z, t, fp_weight=1.0)
