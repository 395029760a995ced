"""The decision tools of the studies: refuse.py, crop_mix.py, pool_field.py, compare_field.py and val_crops.py."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sunkit.batch import run_measure
from sunkit.synth import generate_dataset

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def test_refuse_reproduces_the_runs_own_plants_and_follows_the_rule_asked_for(tmp_path):
    from refuse import refuse

    data = generate_dataset(tmp_path / "d", n_plants=2, seed=5, image_scale=0.5, progress=False).parent
    run_measure(data / "samples.csv", tmp_path / "m", masks="labels", progress=False)
    plants = pd.read_csv(tmp_path / "m" / "plants.csv", dtype={"plant_id": str}).set_index("plant_id")
    again = refuse(tmp_path / "m").set_index("plant_id")
    assert list(again.index) == list(plants.index)
    assert np.allclose(again["diameter_mm"], plants["diameter_mm"], atol=0.01)
    assert np.allclose(again["thickness_mm"], plants["thickness_mm"], atol=0.01, equal_nan=True)
    # views that agree: every disagreement rule gives the same plants
    for rule in ("larger", "front", "front_unless_elongated"):
        assert np.allclose(refuse(tmp_path / "m", disagree_rule=rule)["diameter_mm"], plants["diameter_mm"], atol=0.01)
    withheld = refuse(tmp_path / "m", withhold_larger_side=True)  # and no side view larger than its front
    assert np.allclose(withheld["thickness_mm"], plants["thickness_mm"], atol=0.01, equal_nan=True)
    far = refuse(tmp_path / "m", withhold_far_apart=0.5)  # nor views more than half apart
    assert np.allclose(far["thickness_mm"], plants["thickness_mm"], atol=0.01, equal_nan=True)


def test_crop_mix_takes_the_first_rows_of_each_set_with_paths_relative_to_the_mix(tmp_path):
    data = generate_dataset(tmp_path / "a", n_plants=2, seed=6, image_scale=0.25, progress=False).parent
    out = tmp_path / "mix"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "crop_mix.py"), str(out), f"{data}:3", f"{data}:1"],
                   check=True, capture_output=True, timeout=120)
    mix = pd.read_csv(out / "samples.csv", dtype={"plant_id": str})
    assert len(mix) == 4 and mix["plant_id"].str.startswith(data.name + "_").all()
    assert all((out / p).resolve().is_file() for p in mix["color"])
    bad = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "crop_mix.py"), str(out), f"{data}:99"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "fewer than 99" in bad.stderr


def test_pooled_scores_of_one_run_twice_are_its_own_score(tmp_path):
    from eval_field import score, score_pooled

    data = generate_dataset(tmp_path / "d", n_plants=3, seed=7, image_scale=0.5, progress=False).parent
    run_measure(data / "samples.csv", tmp_path / "m", masks="labels", progress=False)
    plants = pd.read_csv(tmp_path / "m" / "plants.csv", dtype={"plant_id": str})
    one = score(plants, data / "truth.csv")
    two = score_pooled([(plants, data / "truth.csv"), (plants, data / "truth.csv")])
    assert two["plants"] == 2 * one["plants"]
    for k in ("diameter_mape", "thickness_mape", "diameter_coverage", "thickness_coverage"):
        assert two[k] == one[k], k
    assert two["diameter_off_15pct"] == 2 * one["diameter_off_15pct"]
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "pool_field.py"), str(tmp_path / "m"), str(data)],
                         check=True, capture_output=True, text=True, timeout=120).stdout
    assert '"diameter_mape": ' + str(one["diameter_mape"]) in out


def test_oracle_axis_measures_a_models_polygons_with_the_label_runs_axis(tmp_path):
    import shutil

    from oracle_axis import label_axes, main

    import sunkit.measure.side as side

    data = generate_dataset(tmp_path / "d", n_plants=2, seed=5, image_scale=0.5, progress=False).parent
    run_measure(data / "samples.csv", tmp_path / "lab", masks="labels", progress=False)
    axes = label_axes(tmp_path / "lab")
    assert sorted(axes) == ["p0001", "p0002"] and all(abs(np.linalg.norm(a) - 1) < 1e-6 for a in axes.values())
    seg = tmp_path / "seg"  # the label polygons stand in for a model's
    seg.mkdir()
    for pid in axes:
        shutil.copy(data / "captures" / f"{pid}_side_labels.txt", seg / f"{pid}_side_color.txt")
    search = side._search_band
    main([str(data), str(seg), str(tmp_path / "lab"), "--out", str(tmp_path / "e.csv")])
    assert side._search_band is search  # the oracle's patch is undone
    e = pd.read_csv(tmp_path / "e.csv").dropna()
    assert len(e) >= 1
    # the label run's axis (found with the label defaults) is at least as good as the one the
    # model defaults find in the same masks, and the two runs differ: the oracle took effect
    assert (e["oracle_axis_pct"].abs() <= e["own_pct"].abs() + 1.0).all()
    assert not np.allclose(e["oracle_axis_pct"], e["own_pct"])


def test_no_thickness_reasons_counts_the_first_reason_of_each_side_view_without_one():
    from pool_field import no_thickness_reasons

    views = pd.DataFrame({
        "view": ["side", "side", "side", "side", "front", "side"],
        "thickness_mm": [np.nan, np.nan, np.nan, 30.0, np.nan, np.nan],
        "flags": ["axis_from_band;thickness_withheld_few_band_points", "too_few_points",
                  "thickness_withheld_boundary_hidden;too_few_points", "axis_from_band", "", None],
    })
    assert no_thickness_reasons(views) == {"thickness_withheld_few_band_points": 1, "too_few_points": 1,
                                           "thickness_withheld_boundary_hidden": 1, "other": 1}


def test_band_boundaries_compares_the_two_planes_of_two_mask_sources_on_one_axis(tmp_path, capsys):
    import json
    import shutil

    from band_boundaries import main

    import sunkit.measure.side as side

    data = generate_dataset(tmp_path / "d", n_plants=2, seed=5, image_scale=0.5, progress=False).parent
    run_measure(data / "samples.csv", tmp_path / "lab", masks="labels", progress=False)
    seg = tmp_path / "seg"  # the label polygons stand in for a model's: every shift is zero
    seg.mkdir()
    for pid in ("p0001", "p0002"):
        shutil.copy(data / "captures" / f"{pid}_side_labels.txt", seg / f"{pid}_side_color.txt")
    search, thickness = side._search_band, side._band_thickness
    rc = main([str(data), str(seg), str(tmp_path / "lab"), "--out", str(tmp_path / "b.csv"), "--depth-back",
               "--image-step"])
    assert side._search_band is search and side._band_thickness is thickness  # the patches are undone
    assert rc == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    b = pd.read_csv(tmp_path / "b.csv").dropna(subset=["model_mm"])
    assert len(b) >= 1 and out["with_both"] == len(b)
    assert np.allclose(b["front_shift_mm"], 0.0) and np.allclose(b["back_shift_mm"], 0.0)
    assert np.allclose(b["model_pct"], b["labels_pct"])
    # the depth-only back plane is a separate estimate of the same thickness
    assert np.allclose(b["model_depth_back_pct"], b["labels_depth_back_pct"], equal_nan=True)
    assert "thickness_mape_labels_depth_back" in out or out["with_depth_back"] == 0
    # the image-step statistics are shares and ratios of the label back curve
    st = b.dropna(subset=["labels_step_within_1px"])
    assert out["with_image_step"] == len(st) >= 1
    assert ((st["labels_step_within_1px"] >= 0) & (st["labels_step_within_1px"] <= 1)).all()
    assert (st["labels_grey_ratio_behind"] > 0).all()


def test_field_aim_finds_the_neighbour_nearer_the_image_centre_and_lists_the_tail(tmp_path):
    from field_aim import tail, view_rows

    # field_tune8 p0030 (benchmarks/field.md): a nearer neighbour's head is more central than the plant
    rows = {r["view"]: r for r in view_rows(888, 29)}
    front = rows["front"]
    assert set(rows) == {"front", "side"} and 0.0 <= front["target_deg"] < 20.0
    assert front["neighbour_nearer_axis"] and front["neighbour_deg"] < front["target_deg"]
    assert front["neighbour_z_mm"] < front["target_z_mm"] and front["neighbour_lower_cost"]
    views = pd.DataFrame([{"plant_id": "p0001", "neighbour_nearer_axis": True},
                          {"plant_id": "p0002", "neighbour_nearer_axis": False}])
    pd.DataFrame({"plant_id": ["p0001", "p0002", "p0003"], "diameter_mm": [100.0, 260.0, 201.0],
                  "flags": ["", "views_disagree", ""]}).to_csv(tmp_path / "plants.csv", index=False)
    pd.DataFrame({"plant_id": ["p0001", "p0002", "p0003"],
                  "diameter_mm": [200.0, 200.0, 200.0]}).to_csv(tmp_path / "truth.csv", index=False)
    got = tail(tmp_path, tmp_path, views)
    assert list(got["plant_id"]) == ["p0001", "p0002"]  # -50 % and +30 %, sorted; p0003 is 0.5 % off
    assert list(got["neighbour_nearer_axis"]) == [True, False]


def test_a_plant_far_off_is_explained_only_by_a_flag_that_concerns_its_diameter(tmp_path):
    from eval_field import score

    truth = tmp_path / "truth.csv"
    pd.DataFrame({"plant_id": ["a", "b", "c", "d"], "diameter_mm": [200.0, 210.0, 220.0, 230.0],
                  "thickness_mm": [30.0, 31.0, 32.0, 33.0]}).to_csv(
        truth, index=False)
    plants = pd.DataFrame({
        "plant_id": ["a", "b", "c", "d"], "diameter_mm": [260.0, 270.0, 280.0, 231.0],
        "thickness_mm": [30.0, 31.0, 32.0, 33.0],
        "diameter_source": ["front", "front", "side", "front"],
        # a: only the side view is flagged; b: the front is; c: the fusion is; d: within 15 %
        "flags": ["side:axis_from_band", "front:outline_occluded", "views_disagree", ""],
    })
    s = score(plants, truth)
    assert (s["diameter_off_15pct"], s["diameter_off_15pct_unflagged"], s["diameter_off_15pct_unexplained"]) == (3, 0, 1)


def test_compare_field_counts_the_fronts_that_moved_and_pools_the_sets(tmp_path):
    from compare_field import fronts_moved, main

    views = pd.DataFrame({"plant_id": ["a", "a", "b", "c", "d"], "view": ["front", "side", "front", "front", "front"],
                          "diameter_mm": [100.0, 50.0, 200.0, 150.0, float("nan")]})
    cand = views.copy()
    cand.loc[1, "diameter_mm"] = 10.0  # a side view: not counted
    cand.loc[2, "diameter_mm"] = 201.9  # 0.95 %: not moved
    assert fronts_moved(views, cand) == 0
    cand.loc[3, "diameter_mm"] = 152.0  # 1.3 %
    cand.loc[4, "diameter_mm"] = 90.0  # measured in one run only
    assert fronts_moved(views, cand) == 2

    data = generate_dataset(tmp_path / "d", n_plants=2, seed=8, image_scale=0.5, progress=False).parent
    for run in ("base", "cand"):  # the same measurement twice: nothing moves
        for sub in ("model_central", "labels"):
            run_measure(data / "samples.csv", tmp_path / run / sub, masks="labels", progress=False)
    out = tmp_path / "table.md"
    assert main(["--base", str(tmp_path / "base"), str(tmp_path / "base"), "--cand", str(tmp_path / "cand"),
                 str(tmp_path / "cand"), "--data", str(data), str(data), "--name", "X", "--out", str(out)]) == 0
    rows = [r for r in out.read_text().splitlines() if r.startswith("| ")][1:]
    assert len(rows) == 2 * 2 + 2 + 1 + 4 and rows[4].startswith("| pooled, 4 | model_central")
    scored, paired = rows[:6], rows[7:]  # rows[6]: the paired table's header
    for r in scored:
        cells = [c.strip() for c in r.strip("|").split("|")]
        assert cells[-1] == "0"
        a, b = cells[2].split(" / ")
        assert a == b
    assert len(paired) == 2 * 2  # per mask source and trait: no difference, on every plant measured
    for r in paired:
        assert r.endswith("| +0.000 [+0.000, +0.000] |"), r


def test_compare_field_pairs_the_plants_both_runs_measure(tmp_path):
    from compare_field import paired_difference

    truth = tmp_path / "truth.csv"
    pd.DataFrame({"plant_id": ["a", "b", "c"], "diameter_mm": [100.0, 200.0, 100.0],
                  "thickness_mm": [10.0, 20.0, 40.0]}).to_csv(truth, index=False)
    base = pd.DataFrame({"plant_id": ["a", "b", "c"], "diameter_mm": [101.0, 200.0, 100.0],
                         "thickness_mm": [11.0, 22.0, 20.0]})  # 10 %, 10 %, 50 %
    cand = pd.DataFrame({"plant_id": ["a", "b", "c"], "diameter_mm": [101.0, 202.0, 100.0],
                         "thickness_mm": [10.5, 21.0, float("nan")]})  # 5 %, 5 %, withheld
    t = paired_difference([(base, cand, truth)], "thickness")
    # the candidate's own MAPE (5 %) is 18.3 points below the base's (23.3 %), but on the two plants
    # both measure it is 5 points below, and its withheld plant does not count
    assert (t["n"], t["base"], t["cand"], t["diff"]) == (2, 10.0, 5.0, -5.0)
    assert t["lo"] == t["hi"] == -5.0  # every resample of two equal differences
    d = paired_difference([(base, cand, truth), (base, base, truth)], "diameter")
    assert d["n"] == 6 and d["diff"] == round(1.0 / 6, 3) and d["lo"] <= d["diff"] <= d["hi"]
    assert paired_difference([(base.iloc[:0], cand, truth)], "diameter")["n"] == 0


def test_val_crops_scores_an_edge_model_on_every_row_of_a_crop_set(tmp_path):
    from val_crops import main

    from sunkit.seg.weights import DEFAULT_EDGE_WEIGHTS
    from sunkit.synth.crops import CropSpec, write_crop_set

    csv = write_crop_set(tmp_path / "crops", 2, CropSpec(seed=4), progress=False)
    assert main([str(csv), str(DEFAULT_EDGE_WEIGHTS), "--imgsz", "160", "--out", str(tmp_path / "v.json")]) == 0
    res = json.loads((tmp_path / "v.json").read_text())[str(DEFAULT_EDGE_WEIGHTS)]
    assert res["n_images"] == 2 and 0.0 <= res["mask_map"] <= res["mask_map50"] <= 1.0
    with pytest.raises(SystemExit):
        main([str(csv), str(tmp_path / "missing.pt")])
