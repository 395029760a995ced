"""Tiny analytic RGB-D datasets for the batch-runner tests (not a test module).

A front view sees a flat disc facing the camera; a side view sees the rim band of a short cylinder
whose axis is the camera's x axis. Both are rendered exactly (no noise), at 160 x 120 pixels, with
label polygons traced from the rendered masks, so a dataset of a few plants is written in
milliseconds and every capture is measurable.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sunkit.io import Capture, Intrinsics, LabelInstance, polygons_from_mask, write_capture, write_labels

WIDTH, HEIGHT = 160, 120
FX = FY = 300.0
BACKGROUND_MM = 1500


def intrinsics() -> Intrinsics:
    return Intrinsics(width=WIDTH, height=HEIGHT, fx=FX, fy=FY, cx=(WIDTH - 1) / 2, cy=(HEIGHT - 1) / 2)


def _pixel_rays() -> tuple[np.ndarray, np.ndarray]:
    u, v = np.meshgrid(np.arange(WIDTH, dtype=float), np.arange(HEIGHT, dtype=float))
    return (u - (WIDTH - 1) / 2) / FX, (v - (HEIGHT - 1) / 2) / FY


def render_front(diameter_mm: float, distance_mm: float) -> tuple[Capture, np.ndarray]:
    """A disc facing the camera at ``distance_mm``: (capture, (2, H, W) bool masks)."""
    rx, ry = _pixel_rays()
    r = diameter_mm / 2
    disc = (rx * distance_mm) ** 2 + (ry * distance_mm) ** 2 <= r**2
    depth = np.where(disc, distance_mm, BACKGROUND_MM).astype(np.uint16)
    color = np.zeros((HEIGHT, WIDTH, 3), np.uint8)
    color[...] = (40, 120, 30)
    color[disc] = (110, 70, 20)
    masks = np.stack([disc, np.zeros_like(disc)])
    return Capture(color, depth, intrinsics()), masks


def render_side(diameter_mm: float, thickness_mm: float, distance_mm: float) -> tuple[Capture, np.ndarray]:
    """The rim band of a cylinder (axis = camera x) whose nearest point is at ``distance_mm``."""
    rx, ry = _pixel_rays()
    r = diameter_mm / 2
    zc = distance_mm + r
    # ray (rx, ry, 1) * t meets y^2 + (z - zc)^2 = r^2
    a = ry**2 + 1
    b = -2 * zc
    c = zc**2 - r**2
    disc_ = b**2 - 4 * a * c
    hit = disc_ >= 0
    t = np.where(hit, (-b - np.sqrt(np.where(hit, disc_, 0))) / (2 * a), 0)
    band = hit & (np.abs(rx * t) <= thickness_mm / 2) & (t > 0)
    depth = np.where(band, np.round(t), BACKGROUND_MM).astype(np.uint16)
    color = np.zeros((HEIGHT, WIDTH, 3), np.uint8)
    color[...] = (40, 120, 30)
    color[band] = (150, 140, 60)
    masks = np.stack([np.zeros_like(band), band])
    return Capture(color, depth, intrinsics()), masks


def labels_from_masks(masks: np.ndarray) -> list[LabelInstance]:
    out = []
    for cls in range(masks.shape[0]):
        for poly in polygons_from_mask(masks[cls]):
            out.append(LabelInstance(cls=cls, polygon=poly, conf=None))
    return out


def write_plant_views(folder: Path, plant_id: str, diameter_mm: float, thickness_mm: float, distance_mm: float) -> list[dict]:
    """Write the front and side captures of one plant; return their manifest rows."""
    rows = []
    for view in ("front", "side"):
        if view == "front":
            capture, masks = render_front(diameter_mm, distance_mm)
        else:
            capture, masks = render_side(diameter_mm, thickness_mm, distance_mm)
        stem = f"{plant_id}_{view}"
        write_capture(capture, folder / f"{stem}_color.png", folder / f"{stem}_depth.png", folder / f"{stem}.json")
        write_labels(folder / f"{stem}.txt", labels_from_masks(masks))
        rows.append(
            {
                "plant_id": plant_id,
                "view": view,
                "color": f"{stem}_color.png",
                "depth": f"{stem}_depth.png",
                "intrinsics": f"{stem}.json",
                "labels": f"{stem}.txt",
                "split": "test",
                "site": "field-a",
            }
        )
    return rows


PLANTS = (  # plant_id, diameter_mm, thickness_mm, distance_mm
    ("p1", 90.0, 30.0, 480.0),
    ("p2", 100.0, 34.0, 520.0),
    ("p3", 80.0, 26.0, 450.0),
    ("p4", 95.0, 32.0, 500.0),
)


def write_dataset(folder: Path, plants=PLANTS) -> Path:
    """Write a small analytic dataset and its samples.csv; return the CSV path."""
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for plant_id, d, t, z in plants:
        rows += write_plant_views(folder, plant_id, d, t, z)
    csv = folder / "samples.csv"
    pd.DataFrame(rows).to_csv(csv, index=False, lineterminator="\n")
    return csv


def read_manifest(csv: Path) -> pd.DataFrame:
    return pd.read_csv(csv, dtype=str, keep_default_na=False)


def write_manifest(df: pd.DataFrame, csv: Path) -> Path:
    df.to_csv(csv, index=False, lineterminator="\n")
    return csv


def table_bytes(out: Path) -> tuple[bytes, bytes]:
    """The bytes of a run's ``views.csv`` and ``plants.csv``."""
    return (out / "views.csv").read_bytes(), (out / "plants.csv").read_bytes()


# fixtures shared by the tests of sunkit.batch (import them into a test module by name)
@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """The four analytic plants written as a dataset; its ``samples.csv``."""
    return write_dataset(tmp_path_factory.mktemp("data"))


@pytest.fixture(scope="module")
def clean_run(dataset, tmp_path_factory) -> Path:
    """One uninterrupted ``run_measure`` of :func:`dataset` from label masks; its output folder."""
    from sunkit.batch import run_measure

    out = tmp_path_factory.mktemp("clean")
    run_measure(dataset, out, masks="labels", progress=False)
    return out

