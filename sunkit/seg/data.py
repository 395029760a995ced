"""Training data for the segmentation model: samples.csv + YOLO-seg labels -> augmented batches.

One capture is one training image.  Its label file may hold several polygons of one class (a rim
band cut by petals); they become **one instance** whose mask is their union and whose box covers
all of them, because the measurement needs the whole region of each class (``data_manifests/CONTRACT.md``).

Augmentation is reproducible and independent of worker scheduling: sample ``i`` of epoch ``e``
draws from ``np.random.default_rng((seed, e, i))`` and the shuffle order of epoch ``e`` from a
torch generator seeded with ``(seed, e)``, so a resumed run sees exactly the batches it would have
seen without the interruption.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import torch
from torch.utils.data import DataLoader, Dataset, Subset
from tqdm.auto import tqdm

from sunkit.errors import ValidationError
from sunkit.io import (
    merge_fragments,
    rasterize_polygons,
    read_color,
    read_depth,
    read_intrinsics,
    read_labels,
    read_samples,
)
from sunkit.seg.augment import (
    AugmentConfig,
    augment_hsv,
    augment_photometric,
    fliplr,
    format_targets,
    letterbox_sample,
    mosaic4,
    random_affine,
    zoom_sample,
)
from sunkit.seg.depth_channel import with_depth

__all__ = ["SegDataset", "collate", "build_dataloader"]

log = logging.getLogger(__name__)


class SegDataset(Dataset):
    """Labelled captures of one split as training (or plain letterboxed) samples.

    Parameters
    ----------
    samples : path or pandas.DataFrame
        A ``samples.csv`` (read with :func:`sunkit.io.read_samples`) or its DataFrame.
    split : str or None
        Keep rows of this split (``None`` keeps all rows).  Rows without labels are skipped.
    imgsz : int
        Side of the square training image in pixels (a multiple of 32).
    augment : bool
        Mosaic, random affine, HSV jitter and flips; when False images are only letterboxed.
    hyp : AugmentConfig
        Augmentation strengths.
    classes : sequence of int or None
        Keep only these dataset classes and renumber them ``0..len(classes)-1`` in the given order
        (``[1]`` trains a disc-edge-only model); ``None`` keeps classes 0 and 1.
    seed : int
        Base seed of the per-sample augmentation.
    cache : bool
        Decode and resize every image once, up front, and keep it in memory (recommended on a CPU:
        workers forked afterwards share the cache).  With ``hyp.zoom > 0`` the images are kept at
        their original resolution, which the zoom crops need.
    mask_ratio : int
        Downsampling of the overlap map (4: prototype resolution).
    progress : bool
        Progress bar while caching.
    depth_channel : bool
        Append each row's depth (its ``depth`` and ``intrinsics`` files) as a fourth channel
        (:func:`sunkit.seg.depth_channel.with_depth`, before any resizing); colour augmentation
        leaves it alone. Not with zoom crops.

    Items are dicts with ``img`` (3, imgsz, imgsz) uint8 RGB (4 channels with ``depth_channel``),
    ``cls`` (n,) int64, ``bboxes`` (n, 4) float32 normalised xywh, ``masks`` (imgsz/4, imgsz/4) uint8
    overlap map and ``im_file``.
    """

    def __init__(
        self,
        samples: str | Path | pd.DataFrame,
        *,
        split: str | None = "train",
        imgsz: int = 320,
        augment: bool = True,
        hyp: AugmentConfig | None = None,
        classes=None,
        seed: int = 0,
        cache: bool = True,
        mask_ratio: int = 4,
        progress: bool = False,
        depth_channel: bool = False,
    ):
        df = samples if isinstance(samples, pd.DataFrame) else read_samples(samples)
        where = "<DataFrame>" if isinstance(samples, pd.DataFrame) else str(samples)
        if split is not None:
            df = df[df["split"] == split]
        labelled = df[df["labels"].astype(str) != ""]
        if len(labelled) < len(df):
            log.info("%s: skipping %d unlabelled row(s) of split %r", where, len(df) - len(labelled), split)
        if len(labelled) == 0:
            raise ValidationError(f"{where}: no labelled rows in split {split!r}; expected at least one")
        if imgsz % 32:
            raise ValidationError(f"imgsz: expected a multiple of 32, got {imgsz}")
        self.color_files = labelled["color"].astype(str).tolist()
        self.label_files = labelled["labels"].astype(str).tolist()
        self.depth_channel = bool(depth_channel)
        if self.depth_channel:
            if augment and hyp is not None and hyp.zoom > 0:
                raise ValidationError("depth_channel: zoom crops are not supported with a depth channel "
                                      "(train on pre-cut crops, augment zoom 0)")
            missing = [c for c in ("depth", "intrinsics") if c not in labelled.columns]
            if missing:
                raise ValidationError(f"{where}: depth_channel needs the column(s) {missing}")
            self.depth_files = labelled["depth"].astype(str).tolist()
            self.intrinsics_files = labelled["intrinsics"].astype(str).tolist()
        self.imgsz = int(imgsz)
        self.augment = bool(augment)
        self.hyp = hyp if hyp is not None else AugmentConfig()
        self.classes = [0, 1] if classes is None else [int(c) for c in classes]
        self.seed = int(seed)
        self.mask_ratio = int(mask_ratio)
        self.epoch = 0
        # zoom crops cut the original image, so it is kept (and resized on load for the other paths)
        self._native = self.augment and self.hyp.zoom > 0
        self._cache: list | None = None
        if cache:
            self._cache = [
                self._read(i)
                for i in tqdm(range(len(self)), desc="caching images", disable=not progress, leave=False)
            ]

    def __len__(self) -> int:
        return len(self.color_files)

    def set_epoch(self, epoch: int) -> None:
        """Select the augmentation stream of ``epoch`` (call before building that epoch's loader)."""
        self.epoch = int(epoch)

    def close_mosaic(self) -> None:
        """Switch mosaic off (the last epochs of the schedule train on single letterboxed images)."""
        self.hyp = replace(self.hyp, mosaic=0.0)

    # ------------------------------------------------------------------ loading
    def _resize(self, img: np.ndarray) -> np.ndarray:
        h0, w0 = img.shape[:2]
        r = self.imgsz / max(h0, w0)
        if r != 1:
            w, h = max(1, round(w0 * r)), max(1, round(h0 * r))
            img = cv2.resize(img, (w, h), interpolation=cv2.INTER_LINEAR)  # as the letterbox
        return img

    def _read(self, i: int) -> tuple[np.ndarray, np.ndarray, list[list[np.ndarray]]]:
        """Decoded image (resized to long side ``imgsz`` unless zoom crops need it whole) plus its
        merged instances as normalised polygons."""
        img = read_color(self.color_files[i])
        if self.depth_channel:
            depth = read_depth(self.depth_files[i])
            if depth.shape != img.shape[:2]:
                raise ValidationError(f"{self.depth_files[i]}: depth is {depth.shape}, its colour image "
                                      f"{self.color_files[i]} is {img.shape[:2]}")
            img = with_depth(img, depth * read_intrinsics(self.intrinsics_files[i]).mm_per_unit)
        if not self._native:
            img = self._resize(img)
        cls, polys = [], []
        for c, insts in merge_fragments(read_labels(self.label_files[i])).items():
            if c in self.classes:
                cls.append(self.classes.index(c))
                polys.append([inst.polygon for inst in insts])
        return img, np.asarray(cls, dtype=np.int64), polys

    def load(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample ``i`` resized to long side ``imgsz``: image (h, w, 3) uint8, classes (n,), masks (n, h, w) bool."""
        img, cls, polys = self._cache[i] if self._cache is not None else self._read(i)
        if self._native:
            img = self._resize(img)
        h, w = img.shape[:2]
        size = np.array([w, h], dtype=np.float64)
        masks = np.zeros((len(cls), h, w), dtype=bool)
        for k, frags in enumerate(polys):
            masks[k] = rasterize_polygons([p * size for p in frags], h, w)
        return img, cls, masks

    # ------------------------------------------------------------------ items
    def __getitem__(self, index: int) -> dict:
        rng = np.random.default_rng((self.seed, self.epoch, int(index)))
        hyp = self.hyp
        s = self.imgsz
        if self.augment and hyp.zoom > 0 and rng.random() < hyp.zoom:
            img0, cls, polys = self._cache[index] if self._cache is not None else self._read(index)
            size = np.array(img0.shape[1::-1], dtype=np.float64)
            img, cls, masks = zoom_sample(
                img0, cls, [[p * size for p in frags] for frags in polys], s, rng,
                margin=(hyp.zoom_min, hyp.zoom_max), jitter=hyp.zoom_jitter,
            )
        elif self.augment and rng.random() < hyp.mosaic:
            others = rng.integers(0, len(self), size=3)
            tiles = [self.load(index)] + [self.load(int(j)) for j in others]
            img, cls, masks = mosaic4(tiles, s, rng)
            img, cls, masks = random_affine(
                img, cls, masks, out_size=s, scale=hyp.scale, translate=hyp.translate, rng=rng
            )
        else:
            img, cls, masks = letterbox_sample(*self.load(index), s)
            if self.augment:
                img, cls, masks = random_affine(
                    img, cls, masks, out_size=s, scale=hyp.scale, translate=hyp.translate, rng=rng
                )
        if self.augment:
            # colour augmentation leaves a depth channel alone; the flip moves it with the image
            rgb, extra = np.ascontiguousarray(img[..., :3]), img[..., 3:]
            rgb = augment_hsv(rgb, hgain=hyp.hsv_h, sgain=hyp.hsv_s, vgain=hyp.hsv_v, rng=rng)
            if rng.random() < hyp.fliplr:
                rgb, masks = fliplr(rgb, masks)
                extra = np.ascontiguousarray(extra[:, ::-1])
            # last, so a recipe without it draws exactly what it drew before
            rgb = augment_photometric(rgb, white_balance=hyp.white_balance, blur=hyp.blur, noise=hyp.noise, rng=rng)
            img = np.concatenate([rgb, extra], axis=2) if extra.shape[2] else rgb
        out = format_targets(img, cls, masks, mask_ratio=self.mask_ratio)
        out["im_file"] = self.color_files[index]
        return out


def collate(items: list[dict]) -> dict:
    """Stack dataset items into a batch.

    Returns
    -------
    dict
        ``img`` (B, 3, H, W) uint8; ``cls`` (N,) float32; ``bboxes`` (N, 4) float32 normalised xywh;
        ``batch_idx`` (N,) float32 image index of each instance; ``masks`` (B, H/4, W/4) uint8 overlap
        maps; ``im_file`` list of B paths.
    """
    return {
        "img": torch.from_numpy(np.stack([it["img"] for it in items])),
        "cls": torch.from_numpy(np.concatenate([it["cls"] for it in items]).astype(np.float32)),
        "bboxes": torch.from_numpy(np.concatenate([it["bboxes"] for it in items]).reshape(-1, 4)),
        "batch_idx": torch.from_numpy(
            np.concatenate([np.full(len(it["cls"]), i, dtype=np.float32) for i, it in enumerate(items)])
        ),
        "masks": torch.from_numpy(np.stack([it["masks"] for it in items])),
        "im_file": [it["im_file"] for it in items],
    }


def _worker_init(_worker_id: int) -> None:
    torch.set_num_threads(1)


def build_dataloader(
    dataset: SegDataset,
    *,
    batch: int,
    workers: int,
    shuffle: bool,
    seed: int,
    epoch: int,
    max_batches: int | None = None,
) -> DataLoader:
    """One epoch's loader: shuffle order seeded by ``(seed, epoch)``, loading in ``workers`` processes.

    Workers are not persistent: each epoch forks fresh ones from the dataset's current state (its
    epoch and whether mosaic is closed), which keeps every epoch reproducible on its own.

    Parameters
    ----------
    dataset : SegDataset
    batch, workers : int
        Batch size and loading processes (0: the main process).
    shuffle : bool
        Random order (a permutation drawn from the ``(seed, epoch)`` generator).
    seed, epoch : int
        Select the order and the augmentation stream.
    max_batches : int, optional
        Load only the first ``max_batches`` batches of that order (a random subset when shuffled).
    """
    dataset.set_epoch(epoch)
    if workers > 0:
        # OpenCV's thread pool does not survive fork: reconfiguring it inside a worker can hang, so the
        # parent switches it to serial before forking and the workers inherit that setting.
        cv2.setNumThreads(1)
    gen = torch.Generator()
    gen.manual_seed(int(seed) * 100_003 + int(epoch))
    order = torch.randperm(len(dataset), generator=gen).tolist() if shuffle else list(range(len(dataset)))
    if max_batches is not None:
        order = order[: int(max_batches) * batch]
    return DataLoader(
        Subset(dataset, order),
        batch_size=batch,
        shuffle=False,
        num_workers=workers,
        collate_fn=collate,
        worker_init_fn=_worker_init if workers > 0 else None,
        drop_last=False,
        persistent_workers=False,
        prefetch_factor=4 if workers > 0 else None,
    )
