"""Training data pipeline: fragment merging, overlap maps, augmentation geometry, reproducibility."""

import numpy as np
import pandas as pd
import pytest
import torch
from seg_train_helpers import DISC_RGB, EDGE_RGB, make_dataset

from sunkit.errors import ValidationError
from sunkit.io import read_labels
from sunkit.seg.augment import (
    AugmentConfig,
    augment_hsv,
    augment_photometric,
    fliplr,
    format_targets,
    mosaic4,
    random_affine,
)
from sunkit.seg.data import SegDataset, build_dataloader, collate


@pytest.fixture(scope="module")
def samples(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("segdata"), n=6, n_val=2)


def test_dataset_fragments_of_a_class_become_one_instance(samples):
    ds = SegDataset(samples, split="train", imgsz=128, augment=False, cache=False)
    item = ds[0]
    assert sorted(item["cls"].tolist()) == [0, 1]
    # the union of both rim fragments, letterboxed: 128 / 128 px wide source -> ratio 1, pad 16 rows
    frags = [i.polygon for i in read_labels(ds.label_files[0]) if i.cls == 1]
    pts = np.concatenate(frags) * [128, 96] + [0, 16]
    x1, y1 = pts.min(0)
    x2, y2 = pts.max(0)
    cx, cy, w, h = item["bboxes"][list(item["cls"]).index(1)] * 128
    assert (cx - w / 2, cx + w / 2) == pytest.approx((x1, x2), abs=1.5)
    assert (cy - h / 2, cy + h / 2) == pytest.approx((y1, y2), abs=1.5)


def test_format_targets_paints_smaller_instances_on_top():
    masks = np.zeros((2, 32, 32), bool)
    masks[0, 8:24, 8:24] = True  # small, listed first
    masks[1, 0:32, 0:32] = True  # large
    out = format_targets(np.zeros((32, 32, 3), np.uint8), np.array([0, 1]), masks)
    assert out["cls"].tolist() == [1, 0]  # sorted by descending area
    assert out["masks"].shape == (8, 8)
    assert out["masks"][0, 0] == 1 and out["masks"][3, 3] == 2


def test_dataset_item_is_reproducible_per_epoch(samples):
    ds = SegDataset(samples, imgsz=64, seed=3)
    a, b = ds[1], ds[1]
    assert np.array_equal(a["img"], b["img"]) and np.array_equal(a["masks"], b["masks"])
    ds.set_epoch(1)
    assert not np.array_equal(ds[1]["img"], a["img"])


def test_dataset_classes_option_keeps_and_renumbers_one_class(samples):
    ds = SegDataset(samples, imgsz=64, augment=False, classes=[1], cache=False)
    item = ds[0]
    assert item["cls"].tolist() == [0]
    assert item["bboxes"][0, 3] < 0.2  # the thin rim band, not the disc


def test_dataset_without_labelled_rows_raises(tmp_path, samples):
    df = pd.read_csv(samples)
    df["labels"] = ""
    csv = samples.parent / "unlabelled.csv"
    df.to_csv(csv, index=False)
    with pytest.raises(ValidationError, match="no labelled rows"):
        SegDataset(csv, imgsz=64)


def _tile(color_mask, size=(48, 64)):
    img = np.zeros((*size, 3), np.uint8)
    img[...] = (0, 0, 255)
    m = np.zeros(size, bool)
    m[10:30, 20:50] = True
    img[m] = color_mask
    return img, np.array([0]), m[None]


def test_mosaic_and_affine_move_masks_with_their_pixels():
    rng = np.random.default_rng(0)
    tiles = [_tile(DISC_RGB), _tile(EDGE_RGB), _tile(DISC_RGB), _tile(EDGE_RGB)]
    img, cls, masks = mosaic4(tiles, 64, rng)
    img, cls, masks = random_affine(img, cls, masks, out_size=64, scale=0.3, translate=0.1, rng=rng)
    assert len(cls) >= 1
    for m in masks:
        colours = img[m]
        on_target = np.all(colours == DISC_RGB, 1) | np.all(colours == EDGE_RGB, 1)
        assert on_target.mean() > 0.8  # only interpolated boundary pixels differ


def test_fliplr_mirrors_image_and_masks():
    img, _, masks = _tile(DISC_RGB)
    fi, fm = fliplr(img, masks)
    assert np.array_equal(fi[:, ::-1], img) and np.array_equal(fm[:, :, ::-1], masks)


def test_augment_hsv_zero_gains_is_identity():
    img = np.random.default_rng(0).integers(0, 255, (8, 8, 3), dtype=np.uint8)
    out = augment_hsv(img, hgain=0, sgain=0, vgain=0, rng=np.random.default_rng(1))
    assert np.array_equal(out, img)


def test_augment_photometric_zero_is_identity_and_draws_nothing():
    img = np.random.default_rng(0).integers(0, 255, (8, 8, 3), dtype=np.uint8)
    rng = np.random.default_rng(1)
    out = augment_photometric(img, white_balance=0, blur=0, noise=0, rng=rng)
    assert out is img
    assert rng.random() == np.random.default_rng(1).random()  # older recipes replay the same draws


def test_augment_photometric_casts_blurs_and_adds_noise():
    img = np.full((32, 32, 3), 100, np.uint8)
    img[:, 16:] = 200
    cast = augment_photometric(img, white_balance=0.3, blur=0, noise=0, rng=np.random.default_rng(2))
    r, g, b = (cast[..., c].astype(float) / img[..., c] for c in range(3))
    assert np.allclose(g, 1.0)
    assert np.log(r).mean() == pytest.approx(-np.log(b).mean(), abs=0.02)  # red and blue move oppositely
    assert 0.0 < abs(np.log(r).mean()) <= 0.3 + 0.01
    blurred = augment_photometric(img, white_balance=0, blur=1.0, noise=0, rng=np.random.default_rng(3))
    assert 100 < blurred[0, 15, 0] < 200 and blurred[0, 0, 0] == 100  # the step is softened, flats kept
    noisy = augment_photometric(img, white_balance=0, blur=0, noise=20, rng=np.random.default_rng(4))
    assert noisy.dtype == np.uint8 and 0 < np.abs(noisy.astype(int) - img).mean() < 20


def test_dataset_applies_the_photometric_shift_only_when_configured(samples):
    plain = SegDataset(samples, imgsz=64, augment=True, hyp=AugmentConfig(mosaic=0.0))
    shifted = SegDataset(samples, imgsz=64, augment=True, hyp=AugmentConfig(mosaic=0.0, noise=30.0))
    a, b = plain[0], shifted[0]
    assert np.array_equal(a["masks"], b["masks"])  # the geometry is drawn before, and is the same
    assert not np.array_equal(a["img"], b["img"])


def test_collate_indexes_instances_by_image(samples):
    ds = SegDataset(samples, imgsz=64, augment=False)
    batch = collate([ds[0], ds[1]])
    assert batch["img"].shape == (2, 3, 64, 64) and batch["img"].dtype == torch.uint8
    assert batch["masks"].shape == (2, 16, 16)
    assert batch["batch_idx"].tolist() == [0.0, 0.0, 1.0, 1.0]
    assert batch["bboxes"].shape == (4, 4)


# on a machine with one core torch warns that two workers exceed it; the batches are still compared
@pytest.mark.filterwarnings("ignore:This DataLoader will create:UserWarning")
def test_build_dataloader_workers_give_the_same_batches(samples):
    ds = SegDataset(samples, imgsz=64)
    b0 = next(iter(build_dataloader(ds, batch=2, workers=0, shuffle=True, seed=0, epoch=2)))
    b2 = next(iter(build_dataloader(ds, batch=2, workers=2, shuffle=True, seed=0, epoch=2)))
    assert b0["im_file"] == b2["im_file"]
    assert torch.equal(b0["img"], b2["img"]) and torch.equal(b0["masks"], b2["masks"])
