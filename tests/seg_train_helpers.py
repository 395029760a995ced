"""Tiny labelled datasets for the segmentation tests (pure numpy/OpenCV drawings, a few KB each)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from sunkit.io import LabelInstance, write_labels

DISC_RGB = (90, 50, 20)
EDGE_RGB = (200, 30, 30)


def make_dataset(root: Path, *, n: int = 6, n_val: int = 2, size=(96, 128), seed: int = 0) -> Path:
    """Write ``n`` captures (the last ``n_val`` in split ``val``) with a disc (class 0) and a rim band
    cut into two fragments (class 1); returns the ``samples.csv`` path."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    h, w = size
    rows = []
    for i in range(n):
        img = np.full((h, w, 3), (40, 120, 40), np.uint8)
        cx, cy = rng.uniform(0.35, 0.65) * w, rng.uniform(0.3, 0.55) * h
        r = rng.uniform(0.15, 0.25) * min(h, w)
        cv2.circle(img, (int(cx), int(cy)), int(r * 1.3), (230, 200, 30), -1)
        t = np.linspace(0, 2 * np.pi, 48, endpoint=False)
        disc = np.stack([cx + r * np.cos(t), cy + r * np.sin(t)], 1)
        cv2.fillPoly(img, [np.round(disc).astype(np.int32)], DISC_RGB)
        band = 0.12 * r + 3
        frags = [
            np.array([[cx - r, cy + r], [cx - 2, cy + r], [cx - 2, cy + r + band], [cx - r, cy + r + band]]),
            np.array([[cx + 2, cy + r], [cx + r, cy + r], [cx + r, cy + r + band], [cx + 2, cy + r + band]]),
        ]
        for f in frags:
            cv2.fillPoly(img, [np.round(f).astype(np.int32)], EDGE_RGB)
        stem = f"p{i:03d}"
        cv2.imwrite(str(root / f"{stem}_color.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(root / f"{stem}_depth.png"), np.full((h, w), 500, np.uint16))
        intr = {
            "width": w,
            "height": h,
            "fx": 100.0,
            "fy": 100.0,
            "cx": w / 2,
            "cy": h / 2,
            "depth_scale": 0.001,
        }
        (root / f"{stem}_intrinsics.json").write_text(json.dumps(intr))
        scale = np.array([w, h], dtype=np.float64)
        insts = [LabelInstance(0, np.clip(disc / scale, 0, 1))]
        insts += [LabelInstance(1, np.clip(f / scale, 0, 1)) for f in frags]
        write_labels(root / f"{stem}_labels.txt", insts)
        rows.append(
            {
                "plant_id": stem,
                "view": "front",
                "color": f"{stem}_color.png",
                "depth": f"{stem}_depth.png",
                "intrinsics": f"{stem}_intrinsics.json",
                "labels": f"{stem}_labels.txt",
                "split": "val" if i >= n - n_val else "train",
            }
        )
    csv = root / "samples.csv"
    pd.DataFrame(rows).to_csv(csv, index=False)
    return csv


def legacy_checkpoint(ckpt: dict) -> dict:
    """``ckpt`` (a checkpoint of the current trainer) in the layout of older checkpoints: one flat
    ``config`` dict (augmentation fields at the top level) into which the resolved optimizer, learning
    rate, momentum, epoch count and validation switch were written, plus ``config._resolved``; no
    ``resolved`` key."""
    res = ckpt["resolved"]
    config = {k: v for k, v in ckpt["config"].items() if k != "augment"}
    config.update(ckpt["config"]["augment"])
    config.update(optimizer=res["optimizer"], lr0=res["lr0"], momentum=res["momentum"],
                  warmup_bias_lr=res["warmup_bias_lr"], epochs=res["epochs"], val=res["val"])
    resolved = {k: res[k] for k in ("num_classes", "classes", "class_names", "n_train", "batches_per_epoch",
                                    "accumulate", "weight_decay_scaled", "warmup_iterations")}
    if res["auto_iterations"] is not None:
        resolved["optimizer_auto"] = {"iterations": res["auto_iterations"], "chosen": res["optimizer"]}
    if res["init_weights_sha256"] is not None:
        resolved["init_weights_sha256"] = res["init_weights_sha256"]
    if res["first_epoch_s"] is not None:
        resolved["epochs_from_budget"] = {"budget_min": config["time_budget_min"], "first_epoch_s": res["first_epoch_s"],
                                          "max_epochs": ckpt["config"]["epochs"], "epochs": res["epochs"]}
    config["_resolved"] = resolved
    return {k: v for k, v in ckpt.items() if k != "resolved"} | {"config": config}
