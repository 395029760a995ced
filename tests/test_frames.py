"""Frames as repeats: several frames of one plant and view (the manifest's ``frame`` column) are measured
separately, combined per view by their median, then fused; K noisy frames beat one."""

import numpy as np
import pandas as pd
import pytest
from batch_helpers import labels_from_masks, render_front, render_side

from sunkit.batch import run_measure
from sunkit.errors import ManifestError
from sunkit.io import Capture, read_samples, write_capture, write_labels

PLANTS = (("p1", 90.0, 30.0, 480.0), ("p2", 100.0, 34.0, 520.0), ("p3", 80.0, 26.0, 450.0),
          ("p4", 95.0, 32.0, 500.0), ("p5", 85.0, 28.0, 470.0), ("p6", 105.0, 36.0, 540.0))


def _noisy(capture: Capture, rng) -> Capture:
    """Depth noise of a real sensor: 1.5 mm per pixel, independent per frame."""
    depth = capture.depth.astype(float)
    hit = depth < 1500
    depth[hit] += rng.normal(0, 1.5, hit.sum())
    return Capture(capture.color, np.round(depth).astype(np.uint16), capture.intrinsics)


def _write_frames(folder, k: int, seed: int = 0):
    """Each plant's front and side view as ``k`` frames: the hand-held camera a few mm nearer or farther
    in each (the pixel grid falls differently on the head), with independent depth noise."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for pid, d, t, z in PLANTS:
        for frame in range(k):
            dz = rng.normal(0, 8.0)
            for view in ("front", "side"):
                cap, masks = render_front(d, z + dz) if view == "front" else render_side(d, t, z + dz)
                stem = f"{pid}_{view}_{frame}"
                write_capture(_noisy(cap, rng), folder / f"{stem}_c.png", folder / f"{stem}_d.png", folder / f"{stem}.json")
                write_labels(folder / f"{stem}.txt", labels_from_masks(masks))
                rows.append({"plant_id": pid, "view": view, "frame": frame, "color": f"{stem}_c.png",
                             "depth": f"{stem}_d.png", "intrinsics": f"{stem}.json", "labels": f"{stem}.txt"})
    csv = folder / "samples.csv"
    pd.DataFrame(rows).to_csv(csv, index=False, lineterminator="\n")
    return csv


def _errors(plants: pd.DataFrame) -> tuple[float, float]:
    truth = {pid: (d, t) for pid, d, t, _ in PLANTS}
    d_err = [abs(r.diameter_mm - truth[r.plant_id][0]) for r in plants.itertuples()]
    t_err = [abs(r.thickness_mm - truth[r.plant_id][1]) for r in plants.itertuples()]
    return float(np.mean(d_err)), float(np.mean(t_err))


def test_k_noisy_frames_give_a_smaller_error_than_one(tmp_path):
    csv = _write_frames(tmp_path / "data", k=5)
    views, plants = run_measure(csv, tmp_path / "k5", masks="labels", progress=False)
    assert (views["status"] == "ok").all(), views["error"].tolist()
    assert (plants["n_views"] == 2).all() and (plants["status"] == "ok").all()
    assert set(views["view_n_frames"]) == {5}
    singles = []
    for frame in range(5):  # each frame alone, as a one-frame run would measure it
        one = pd.read_csv(csv, dtype=str, keep_default_na=False)
        one = one[one["frame"] == str(frame)].drop(columns="frame")
        one.to_csv(tmp_path / "data" / f"one{frame}.csv", index=False)
        _, p1 = run_measure(tmp_path / "data" / f"one{frame}.csv", tmp_path / f"k1_{frame}", masks="labels",
                            progress=False)
        singles.append(_errors(p1))
    d5, t5 = _errors(plants)
    d1, t1 = np.mean([s[0] for s in singles]), np.mean([s[1] for s in singles])
    print(f"mean abs error, 5 frames vs one: diameter {d5:.3f} vs {d1:.3f} mm, thickness {t5:.3f} vs {t1:.3f} mm")
    assert d5 < d1 and t5 < t1, (d5, d1, t5, t1)
    # the view's combination is the frames' median, and its spread is reported
    front = views[(views["plant_id"] == "p1") & (views["view"] == "front")]
    assert front["view_diameter_median_mm"].iloc[0] == pytest.approx(np.median(front["diameter_mm"]), abs=0.01)
    assert plants.set_index("plant_id").loc["p1", "diameter_front_mm"] == pytest.approx(
        np.median(front["diameter_mm"]), abs=0.01)
    assert front["view_diameter_spread_mm"].iloc[0] > 0


def test_frames_of_one_view_must_differ(tmp_path):
    csv = _write_frames(tmp_path / "data", k=1)
    df = pd.read_csv(csv, dtype=str, keep_default_na=False)
    pd.concat([df, df.iloc[[0]]]).to_csv(csv, index=False)
    with pytest.raises(ManifestError, match=r"duplicate \(plant_id, view, frame\) = \(p1, front, 0\)"):
        read_samples(csv)
    df["frame"] = ["x"] + list(df["frame"].iloc[1:])
    df.to_csv(csv, index=False)
    with pytest.raises(ManifestError, match="frame must be a non-negative integer"):
        read_samples(csv)
