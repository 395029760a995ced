"""Label-perfect colour scenes for the segmentation tests (red disc = class 0, green band = class 1)."""

import numpy as np
import pandas as pd

from sunkit.io import Capture, Intrinsics, LabelInstance, rasterize_labels, write_capture, write_labels


def write_scene_set(root, n=3, h=96, w=128, splits=None):
    """Write ``n`` label-perfect captures and ``root/samples.csv``; returns the CSV path.

    The disc (class 0) moves with the index; the band (class 1) is two fragments whose edges sit on
    multiples of 4 px, so 1/4-resolution stand-in prototypes reproduce them exactly.
    """
    root.mkdir(parents=True)
    intr = Intrinsics(width=w, height=h, fx=100.0, fy=100.0, cx=w / 2, cy=h / 2)
    splits = splits or ["val"] * n
    rows = []
    for k in range(n):
        t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
        disc = np.stack([40 + 8 * (k % 3) + 20 * np.cos(t), 44 + 20 * np.sin(t)], 1) / [w, h]
        band_a = np.array([[84, 20], [120, 20], [120, 40], [84, 40]], float) / [w, h]
        band_b = np.array([[84, 52], [120, 52], [120, 72], [84, 72]], float) / [w, h]
        labels = [LabelInstance(0, disc), LabelInstance(1, band_a), LabelInstance(1, band_b)]
        gt = rasterize_labels(labels, h, w)
        color = np.zeros((h, w, 3), np.uint8)
        color[gt[0]] = (255, 0, 0)
        color[gt[1]] = (0, 255, 0)
        depth = np.full((h, w), 500, np.uint16)
        write_capture(Capture(color, depth, intr), root / f"{k}_c.png", root / f"{k}_d.png", root / f"{k}.json")
        write_labels(root / f"{k}.txt", labels)
        rows.append({"plant_id": f"p{k}", "view": "front", "color": f"{k}_c.png", "depth": f"{k}_d.png",
                     "intrinsics": f"{k}.json", "labels": f"{k}.txt", "split": splits[k]})
    pd.DataFrame(rows).to_csv(root / "samples.csv", index=False)
    return root / "samples.csv"
