"""Write the numbered notebooks with nbformat (outputs empty, first code cell tagged ``parameters``).

Run from the repository root: ``.venv/bin/python notebooks/make_notebooks.py``. The .ipynb files are
committed; this script is their source, so edit here and regenerate. Cells call sunkit; the markdown
asks the question before a step and says how to read its result after it.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

IMPORTS_DATA = """\
from pathlib import Path

import numpy as np
import pandas as pd

import sunkit.io
from sunkit import plots, stats"""


def md(text: str):
    return new_markdown_cell(text.strip("\n"))


def code(text: str):
    return new_code_cell(text.strip("\n"))


def params(text: str):
    cell = new_code_cell(text.strip("\n"))
    cell.metadata["tags"] = ["parameters"]
    return cell


def notebook(cells, stem: str = "nb") -> nbformat.NotebookNode:
    nb = new_notebook(cells=list(cells))
    for i, cell in enumerate(nb.cells):  # stable ids: regenerating gives the same file
        cell["id"] = f"{stem[:2]}-{i:02d}"
    nb.metadata["kernelspec"] = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}
    nb.metadata["language_info"] = {"name": "python"}
    return nb


# Shared "get the data" cells -------------------------------------------------------------------

DATA_CELL = """\
data_dir = Path(data_dir)
if not (data_dir / "samples.csv").is_file():
    from sunkit.synth import generate_dataset

    generate_dataset(data_dir, n_plants=n_plants, seed=seed, image_scale=image_scale, progress=False)
samples = sunkit.io.read_samples(data_dir / "samples.csv")
print(f"{samples['plant_id'].nunique()} plants, {len(samples)} captures in {data_dir}")"""

DATA_CELL_CARD = """\
data_dir = Path(data_dir)
if not (data_dir / "samples.csv").is_file():
    if card:  # a dataset card of data_manifests/: regenerated and checked against its checksum
        from sunkit.datasets import build_dataset

        build_dataset(card, data_dir, progress=False)
    else:
        from sunkit.synth import generate_dataset

        generate_dataset(data_dir, n_plants=n_plants, seed=seed, image_scale=image_scale, progress=False)
samples = sunkit.io.read_samples(data_dir / "samples.csv")
print(f"{samples['plant_id'].nunique()} plants, {len(samples)} captures in {data_dir}")"""

MEASURE_CELL = """\
from sunkit.batch import run_measure

run_dir = Path(run_dir)
if not (run_dir / "plants.csv").is_file():
    run_measure(data_dir / "samples.csv", run_dir, masks=masks, progress=False)
plants = stats.read_plants(run_dir / "plants.csv")
reference = sunkit.io.read_measurements(data_dir / "measurements.csv")
pairs = stats.pairs_table(plants, reference)
plants[["plant_id", "diameter_mm", "thickness_mm", "diameter_front_mm", "diameter_side_mm", "status"]]"""


# 00 quickstart ---------------------------------------------------------------------------------

NB00 = [
    md("""
# 00 · Quickstart: from RGB-D captures to head diameter and rim thickness

**Question.** Given a colour + depth capture of a sunflower head from the front and one from the
side, how large is the head (disc diameter, mm) and how thick is its rim (mm), and how close are
those numbers to calliper measurements?

This notebook runs the whole chain once on the demo card, a small synthetic dataset:
data → segmentation masks → point clouds → measurement per view → fusion per plant → agreement with
the manual reference. The other notebooks open each step. With the default parameters it runs in
under a minute on a 2-core CPU; set `n_plants` and `image_scale=1.0` for a full run.
"""),
    params("""
card = "demo"                         # dataset card (data_manifests/demo.yaml: 4 plants); None: the three below
n_plants = 2                          # plants to synthesise when card is None (two captures each)
seed = 7                              # the same seed gives the same bytes
image_scale = 0.5                     # 1.0: real sensor resolution (640x480 .. 1280x720)
masks = "labels"                      # "labels": oracle masks from the label polygons; "model": MBLA-YOLO
out_root = "../runs/notebooks/00_quickstart"
"""),
    code(IMPORTS_DATA),
    md("""
## 1. Data
**What do we measure?** `generate_dataset` writes captures in sunkit's data contract:
`samples.csv` (one row per capture), the colour/depth PNGs with their intrinsics, YOLO-seg labels,
`measurements.csv` (three simulated calliper repeats per trait) and `truth.csv` (the exact generated
values, which real data never has).
"""),
    code("""
out_root = Path(out_root)
data_dir, run_dir, eval_dir = out_root / "data", out_root / "measure", out_root / "evaluate"
"""),
    code(DATA_CELL_CARD),
    md("""
Each plant has a `front` capture (the camera faces the disc) and a `side` capture (it sees the rim
band). Let us look at one front capture with its two classes: `disc_surface` and `disc_edge`.
"""),
    code("""
row = samples[samples["view"] == "front"].iloc[0]
capture = sunkit.io.read_capture(row["color"], row["depth"], row["intrinsics"])
h, w = capture.depth.shape
label_masks = sunkit.io.rasterize_labels(sunkit.io.read_labels(row["labels"]), h, w)
plots.plot_mask_overlay(capture.color, label_masks, title=f"plant {row['plant_id']}, front view")
"""),
    md("""
## 2. Measure every capture and fuse the views per plant
**How large is each head?** `run_measure` back-projects the masked depth pixels to a point cloud in
mm, cleans and completes it, measures the diameter (front and side views) and the rim thickness (side
view), and fuses the two diameters per plant (`fuse="front"`: the front view's diameter, the side
view's as a fallback; `"mean"` is the paper's rule and `"max"` a harvester's safety margin). It writes
`views.csv` and `plants.csv`.
"""),
    code(MEASURE_CELL),
    md("""
A `status` other than `ok` means a view could not give a trustworthy number; its `error` column in
`views.csv` says why, and the plant is left out of the agreement below rather than guessed.

## 3. Agreement with the manual reference
**How close are we to the calliper?** `evaluate_run` writes the contract's `metrics.csv` (R², MAE,
RMSE, bias, MAPE overall and per size interval) and a self-contained `report.html` with interactive
figures. With two plants R² is barely defined; read MAE and bias here, and R² in the full run.
"""),
    code("""
metrics = stats.evaluate_run(run_dir / "plants.csv", data_dir / "measurements.csv", eval_dir,
                             truth_csv=data_dir / "truth.csv", n_boot=200, seed=seed)
print("report:", (eval_dir / "report.html").resolve())
metrics[metrics["interval"] == "overall"]
"""),
    md("""
`bias` is the mean of predicted − measured: positive means sunkit reads larger than the calliper.
The same numbers against the exact synthetic truth are in `metrics_truth.csv`; the difference
between the two tables is the calliper's own error.
"""),
    code("""
sub = pairs[pairs["trait"] == "diameter"]
plots.plot_predicted_vs_measured(sub["plant_id"], sub["measured_mm"], sub["predicted_mm"], trait="diameter")
"""),
    md("""
Points on the dashed 1:1 line are perfect. Next: `01_data_and_synthesis` opens the data,
`03_inference_to_point_clouds` the geometry, `05_residual_analysis` the errors.
"""),
]


# 01 data and synthesis -------------------------------------------------------------------------

NB01 = [
    md("""
# 01 · Data and synthesis

**Question.** What does sunkit read, and how realistic is the synthetic data we test on?

sunkit reads captures in a small data contract (`data_manifests/README.md`): per capture a colour
PNG, an aligned uint16 depth PNG (sensor units × `depth_scale` = metres), the camera intrinsics and,
optionally, YOLO-seg polygons. The synthetic generator writes exactly that, plus the exact values
it rendered (`truth.csv`) and simulated calliper repeats (`measurements.csv`).
"""),
    params("""
n_plants = 3                          # plants to synthesise
seed = 0
image_scale = 0.5                     # 1.0: real sensor resolution
camera = "mixed"                      # "d435", "d455", "hd" or "mixed" (drawn per plant)
profile = "default"                   # parameter ranges: "default", "easy", "hard"
out_root = "../runs/notebooks/01_data"
"""),
    code(IMPORTS_DATA + "\nfrom sunkit.synth import generate_dataset, preview"),
    md("""
## 1. Generate a dataset
**What is in a dataset folder?** The same seed gives the same bytes, so a dataset is described by
its generator parameters (the dataset cards in `data_manifests/`).
"""),
    code("""
data_dir = Path(out_root) / "data"
generate_dataset(data_dir, n_plants=n_plants, seed=seed, camera=camera, profile=profile,
                 image_scale=image_scale, progress=False)
sorted(p.name for p in data_dir.iterdir())
"""),
    md("""
## 2. The manifest
**One row per capture.** `read_samples` checks the fields (required columns, blank IDs, views
`front` or `side`, duplicate plant/view rows) and resolves the paths; extra columns (camera,
distance, view angle ...) are carried through to every output.
"""),
    code("""
samples = sunkit.io.read_samples(data_dir / "samples.csv")
samples[["plant_id", "view", "split", "camera", "width", "height", "distance_mm", "view_angle_deg"]]
"""),
    md("""
## 3. One capture: colour, depth and labels
**What does the camera see?** Below: the colour image, the depth map (blank where the simulated
sensor gave no measurement) and the label polygons of `disc_surface` and
`disc_edge`. Petals and bracts are excluded from both classes, so the rim band is often cut into
fragments; all fragments of a class form one mask.
"""),
    code("""
row = samples.iloc[1]
capture = sunkit.io.read_capture(row["color"], row["depth"], row["intrinsics"])
preview(capture, row["labels"], title=f"plant {row['plant_id']}, {row['view']} view")
"""),
    code("""
plots.plot_depth(capture.depth_mm(), title=f"depth of plant {row['plant_id']}, {row['view']} view (mm)")
"""),
    md("""
## 4. Reference measurements and truth
**How good is the reference itself?** `read_measurements` averages the calliper repeats; comparing
that mean with `truth.csv` shows the operator error that every real evaluation silently includes.
"""),
    code("""
reference = sunkit.io.read_measurements(data_dir / "measurements.csv")
truth = stats.read_plants(data_dir / "truth.csv")
calliper = stats.pairs_table(reference, truth)  # "predicted" = calliper mean, "measured" = truth
reference.merge(truth[["plant_id", "diameter_mm", "thickness_mm"]], on="plant_id", suffixes=("", "_truth"))
"""),
    code("""
stats.metrics_table(calliper, intervals={"diameter": [], "thickness": []})
"""),
    md("""
The calliper's MAE against the truth is the floor below which no method can be shown to be better
with this reference: a sunkit error of that size is indistinguishable from the operator's.
"""),
]


# 02 train segmentation -------------------------------------------------------------------------

NB02 = [
    md("""
# 02 · Training the segmentation model and the ablation table

**Question.** Can MBLA-YOLO learn to segment the disc surface and the rim band, and what do its two
modifications (CKMB in the backbone, LADH as the head) cost and bring compared with YOLOv11n-seg?

**Honesty note.** With the default parameters this notebook trains for a few steps at a tiny image
size on a handful of synthetic images, only to show the loop and its outputs on a CPU in a minute or
two.
Those weights segment nothing useful and the validation numbers it prints mean nothing about the
architecture. The paper's numbers (Tables 2-3) need a full training run: set `epochs`, `imgsz`,
`n_plants` in the parameters cell (and a GPU) for that.
"""),
    params("""
n_plants = 4                          # synthetic plants (x2 captures)
n_val = 1                             # plants held out for validation
seed = 0
image_scale = 0.25                    # small images for a quick CPU demonstration
imgsz = 64                            # training image side (px, multiple of 32); paper-scale: 640
epochs = 1
batch = 4
max_batches = 2                       # stop each epoch after this many batches (None: full epochs)
variant = "mbla-yolo"
ablation_variants = ["yolo11n-seg", "mbla-yolo"]   # all four: add yolo11n-seg-ckmb, yolo11n-seg-ladh
single_task = False                   # the paper: True (one model per class, twice the trainings)
ablation_csv = "../benchmarks/results/ablation.csv"  # the committed CPU run; None: run the smoke recipe
data_dir = "../runs/notebooks/02_train/data"           # made when missing
out_root = "../runs/notebooks/02_train"                # training runs
"""),
    code(IMPORTS_DATA + "\nfrom sunkit.seg import complexity, list_variants\nfrom sunkit.seg.train import TrainConfig, train"),
    md("""
## 1. Model size: parameters and GFLOPs of the four variants
**What does each modification cost?** These numbers depend only on the architecture, so they can be
compared with the paper's Table 2/3 directly (GFLOPs at 640 × 640, the reference convention).
"""),
    code("""
sizes = pd.DataFrame([complexity.model_info(v, num_classes=2, imgsz=640) for v in list_variants()])
sizes
"""),
    md("""
## 2. Training data
**What does the model learn from?** Synthetic captures with their label polygons. The `split`
column decides training and validation images; here the last `n_val` plants are held out, so no
plant is seen in both.
"""),
    code(DATA_CELL),
    code("""
held_out = samples["plant_id"].unique()[-n_val:]
samples["split"] = np.where(samples["plant_id"].isin(held_out), "val", "train")
manifest = data_dir / "samples_trainval.csv"
sunkit.io.write_samples(samples, manifest)
samples.groupby("split")["plant_id"].nunique()
"""),
    md("""
## 3. Train
**Does the loss go down?** `TrainConfig` holds everything a run depends on; the resolved config is
saved inside every checkpoint. Here: a few steps only (see the honesty note).
"""),
    code("""
out_root = Path(out_root)
config = TrainConfig(data=str(manifest), variant=variant, epochs=epochs, imgsz=imgsz,
                     batch=batch, workers=0, seed=seed, out=str(out_root / "train"), threads=1,
                     max_batches=max_batches, progress=False)
best = train(config)
history = pd.read_csv(out_root / "train" / "results.csv")
history.filter(regex=r"^epoch$|loss|mask_map50$|mask_map50_")
"""),
    md("""
Each row is an epoch: training losses and, when validation ran, precision, recall and mAP50 per
class. With a few steps the losses are far from converged; that is expected.

## 4. The ablation table beside the paper's
**Do CKMB and LADH help?** First the part that needs no training: the paper's Tables 2-3 beside our
parameter counts and GFLOPs (fused, 640 px, reference convention) from section 1.
"""),
    code("""
from sunkit.seg.ablation import PAPER_TABLE, AblationRecipe, run_ablation

paper = pd.DataFrame(PAPER_TABLE).T.add_prefix("paper_").rename_axis("variant").reset_index()
ours = sizes.assign(params_M=sizes["params_fused"] / 1e6, gflops=sizes["gflops_fused"])[["variant", "params_M", "gflops"]]
sizes_vs_paper = ours.merge(paper[["variant", "paper_params_M", "paper_gflops"]], on="variant")
sizes_vs_paper.assign(params_ratio=sizes_vs_paper["params_M"] / sizes_vs_paper["paper_params_M"],
                      gflops_ratio=sizes_vs_paper["gflops"] / sizes_vs_paper["paper_gflops"])
"""),
    md("""
Our parameter counts and GFLOPs are computed from the architecture as sunkit builds it (from the
paper's description, `shared/MODEL_SPEC.md`). A ratio near 1 says the variant is the paper's size; a
ratio away from 1 points at a block built or counted differently (`sunkit.seg.complexity` documents
the counting convention).

**Accuracy.** `run_ablation` trains each variant with one recipe and tabulates our mask P, R and
mAP50 per class beside the paper's. By default this cell shows the committed table of a real (short,
CPU-only) run of all four variants, `benchmarks/results/ablation.csv`; its recipe and the command
that made it are in `benchmarks/results/ablation_recipe.yaml`. Set `ablation_csv = None` to run the
smoke recipe here instead (one epoch of `max_batches` batches at `imgsz` px, one two-class model per
variant, only `ablation_variants`): its accuracy columns are near zero and say nothing about the
architectures.
"""),
    code("""
if ablation_csv and Path(ablation_csv).is_file():
    table = pd.read_csv(ablation_csv)
    print(f"showing {ablation_csv} (recipe beside it: {Path(ablation_csv).with_name('ablation_recipe.yaml')})")
else:
    recipe = AblationRecipe(epochs=epochs, imgsz=imgsz, batch=batch, seed=seed, max_batches=max_batches)
    table = run_ablation(manifest, out_root / "ablation", recipe=recipe, variants=ablation_variants,
                         single_task=single_task, progress=False)
metric_cols = [f"{p}{k}" for k in ("surface_P", "surface_R", "surface_map50", "edge_P", "edge_R", "edge_map50")
               for p in ("", "paper_")]
table[["variant", "epochs", "imgsz"] + metric_cols]
"""),
    md("""
Even after a full training, our synthetic images are easier or harder than the paper's field
photographs in ways a table cannot show: compare the *differences between variants* rather than
the absolute values.
"""),
]


# 03 inference to point clouds ------------------------------------------------------------------

NB03 = [
    md("""
# 03 · From masks to point clouds

**Question.** How does a segmented region of a depth image become a clean, complete point cloud in
millimetres, and what does each step change?

Steps: segment → back-project the masked depth pixels (camera frame: x right, y down, z forward, mm)
→ denoise (statistical outliers, main cluster) → fill the holes over a fitted surface (upsample) →
PCA frame (centre, principal axes). The figures are interactive: rotate, zoom, hover.
"""),
    params("""
n_plants = 2
seed = 0
image_scale = 0.5
masks = "labels"                      # "model" to segment with MBLA-YOLO weights
weights = None                        # weights file for model masks; None: the shipped weights
plant_index = 0                       # which plant to look at
upsample = 2                          # synthesised points per pixel side when filling
out_root = "../runs/notebooks/03_clouds"
data_dir = "../runs/notebooks/03_clouds/data"
"""),
    code(IMPORTS_DATA.replace("from sunkit import plots, stats", "from sunkit import cloud, plots, stats")),
    code(DATA_CELL),
    md("""
## 1. Segment one front capture
**Which pixels belong to the disc?** With `masks="labels"` the label polygons are the masks (oracle
segmentation, isolating the geometry from the model); with `masks="model"` the network predicts them.
"""),
    code("""
row = samples[samples["view"] == "front"].iloc[plant_index]
capture = sunkit.io.read_capture(row["color"], row["depth"], row["intrinsics"])
h, w = capture.depth.shape
if masks == "model":
    from sunkit.seg.predict import load_predictor

    class_masks = load_predictor(weights).predict(capture.color).masks  # (2, H, W) bool
else:
    class_masks = sunkit.io.rasterize_labels(sunkit.io.read_labels(row["labels"]), h, w)
plots.plot_mask_overlay(capture.color, class_masks, title=f"plant {row['plant_id']}: masks ({masks})")
"""),
    md("""
## 2. Back-project, denoise, fill
**What does the raw cloud look like, and what do the cleaning steps remove or add?** Raw points
carry sensor noise and 'flying pixels' at depth edges. sunkit denoises the depth image as an
organised cloud (`depth_inliers`: each pixel is compared with the median of its 5 × 5 neighbourhood,
which also drops the unreliable pixels along the mask border), fits a robust quadric to the inliers,
and fills every mask pixel without a trusted depth with a point on that surface (`upsample²` points
per pixel): the same steps `sunkit.measure` runs.
"""),
    code("""
depth_mm = capture.depth_mm()
disc = class_masks[0]
raw = cloud.back_project(depth_mm, disc, capture.intrinsics)
inliers = cloud.depth_inliers(depth_mm, disc)
denoised = cloud.back_project(depth_mm, inliers, capture.intrinsics)
surface = cloud.fit_height_surface(denoised)
filled, measured = cloud.fill(disc, capture.intrinsics, surface, depth_mm=depth_mm, inliers=inliers,
                              upsample=upsample)
print(f"raw {len(raw)}, denoised {len(denoised)}, filled {len(filled)} ({int((~measured).sum())} synthesised)")
plots.plot_cloud_stages({"raw": raw, "denoised": denoised, "filled": filled})
"""),
    md("""
Compare the point counts: the denoised cloud loses the border ring and the outliers; the filled
cloud covers the whole mask, with the synthesised points on the fitted surface where the sensor gave
no depth (glare, steep petals) or an untrusted one. A large drop from raw to denoised means a noisy
capture.

## 3. The PCA frame
**Which way does the head face?** PCA of the completed cloud gives the disc plane (the two largest
axes) and its normal (the smallest axis); sunkit measures in this frame, so tilt does not bias the
diameter.
"""),
    code("""
pose = cloud.standardize_pose(filled)
print("axis std (mm):", np.sqrt(pose.variances).round(1))
plots.plot_pca_frame(filled, center_mm=pose.center, axes=pose.rotation, title="PCA frame (camera coordinates)")
"""),
    md("""
For a flat disc the first two standard deviations are about equal (roughly a quarter of the
diameter; uneven point density from perspective and tilt shifts them a little) and the third is
small (the dome). The cloud in its own frame:
"""),
    code("""
plots.plot_cloud(pose.points, name="disc in the PCA frame", camera_view=False)
"""),
    md("""
## 4. Large clouds: an offscreen render
**What if the cloud has millions of points?** A browser cannot draw them all; pyvista renders them
offscreen to an image.
"""),
    code("""
image = plots.screenshot_cloud(filled, Path(out_root) / "filled.png", window_size=(640, 480))
plots.plot_image(image, title=f"pyvista render of the filled cloud ({len(filled)} points)")
"""),
]


# 04 measurement dual view ----------------------------------------------------------------------

NB04 = [
    md("""
# 04 · Measurement from two views

**Question.** How are the diameter and the rim thickness measured from a front and a side capture,
and does fusing the two views help?

The front view sees the whole disc face (good for the diameter); the side view sees the rim band
(the only view that gives the thickness) and a foreshortened disc. `measure_view` measures one view;
`fuse_plant` combines them (`mean` for phenotyping, `max` for a harvester's safety margin).
"""),
    params("""
n_plants = 3
seed = 0
image_scale = 0.5
masks = "labels"
plant_index = 0
data_dir = "../runs/notebooks/04_measure/data"
run_dir = "../runs/notebooks/04_measure/measure"
"""),
    code(IMPORTS_DATA.replace("from sunkit import plots, stats", "from sunkit import measure, plots, stats")),
    code(DATA_CELL),
    md("""
## 1. One plant, two views
**What does each view give?** Each `ViewMeasurement` records its method, parameters and point count,
so a table row says how it was made. (This step uses the label masks; `masks` applies to the batch
run below.)
"""),
    code("""
plant_id = samples["plant_id"].unique()[plant_index]
views = []
for _, row in samples[samples["plant_id"] == plant_id].iterrows():
    capture = sunkit.io.read_capture(row["color"], row["depth"], row["intrinsics"])
    h, w = capture.depth.shape
    class_masks = sunkit.io.rasterize_labels(sunkit.io.read_labels(row["labels"]), h, w)
    views.append(measure.measure_view(capture, class_masks, view=row["view"]))
pd.DataFrame([v.to_dict() for v in views])
"""),
    code("""
fused = measure.fuse_plant(views, fuse="front")
truth = stats.read_plants(data_dir / "truth.csv").set_index("plant_id").loc[plant_id]
traits = ["diameter_mm", "thickness_mm", "diameter_front_mm", "diameter_side_mm"]
pd.DataFrame({"sunkit": [getattr(fused, k) for k in traits],
              "truth": [truth["diameter_mm"], truth["thickness_mm"], truth["diameter_mm"], truth["diameter_mm"]]},
             index=traits)
"""),
    md("""
## 2. The whole dataset
**Is the fusion better than either view alone?** `run_measure` does the same for every capture
(optionally in parallel with Dask) and writes `views.csv` and `plants.csv`.
"""),
    code(MEASURE_CELL),
    code("""
stats.view_table(plants, reference)
"""),
    md("""
Read the rows `front`, `side` and `fused`: the side view sees the disc at a grazing angle, so its
diameter rests on fewer, noisier boundary points; a mean fusion helps only when the side estimate is
unbiased and not much noisier than the front one. With a few plants the differences are within
noise; run with `n_plants=100` before drawing a conclusion.
"""),
]


# 05 residual analysis --------------------------------------------------------------------------

NB05 = [
    md("""
# 05 · Residual analysis (the paper's Figures 10-13)

**Question.** Plant by plant, how far are sunkit's diameter and thickness from the manual reference
(the mean of the calliper repeats)? Is the error systematic — one sign, growing with head size — or
random?

Conventions: **residual = measured − predicted**, so a positive residual (red sphere) means sunkit
*under-estimates*; **error = predicted − measured** (its mean is the `bias`). The paper evaluates
100 plants; the default parameters below use a few, to run in CI. Set `n_plants = 100` for the
benchmark.
"""),
    params("""
n_plants = 3                          # the paper's benchmark: 100
card = None                           # or a dataset card, e.g. "benchmark"; overrides n_plants, seed, image_scale
seed = 0
image_scale = 0.5                     # 1.0 for the benchmark
masks = "labels"                      # "model" for the full pipeline with MBLA-YOLO
n_boot = 200                          # bootstrap resamples for the confidence intervals
data_dir = "../runs/notebooks/05_residuals/data"        # made when missing
run_dir = "../runs/notebooks/05_residuals/measure"      # made when missing (plants.csv)
eval_dir = "../runs/notebooks/05_residuals/evaluate"
"""),
    code(IMPORTS_DATA),
    md("""
## 1. Predictions and reference
**What are we comparing?** `plants.csv` from `sunkit measure` against `measurements.csv`. If the
folders already hold a run (for instance the 100-plant benchmark), it is reused as it is.
"""),
    code(DATA_CELL_CARD),
    code(MEASURE_CELL),
    md("""
## 2. The numbers
**How large is the error overall?** `evaluate_run` writes `metrics.csv` and `report.html` (all the
figures below in one self-contained file) and returns the table.
"""),
    code("""
metrics = stats.evaluate_run(run_dir / "plants.csv", data_dir / "measurements.csv", eval_dir,
                             truth_csv=data_dir / "truth.csv", n_boot=n_boot, seed=seed)
metrics[metrics["interval"] == "overall"]
"""),
    md("""
MAE and RMSE are in mm, MAPE in percent. RMSE much larger than MAE means a few large errors; a
`bias` of the same size as MAE means the error is mostly systematic (a calibration offset), not
noise. The `_ci_low/_ci_high` columns are 95 % bootstrap intervals over plants: with few plants
they are wide, which is the honest reading.

## 3. Diameter along the plant ID (Fig. 10)
**Does the prediction follow the measurement from plant to plant?** Measured in blue (left axis),
predicted in orange (right axis); both axes share one range so that a gap is a real error.
"""),
    code("""
d = pairs[pairs["trait"] == "diameter"]
plots.plot_along_id(d["plant_id"], d["measured_mm"], d["predicted_mm"], trait="diameter")
"""),
    md("""
## 4. Diameter residuals in 3-D (Fig. 11)
**Where are the large residuals?** x predicted, y measured, z residual; red spheres above the grey
zero plane are under-estimates, blue ones below are over-estimates. Hover a sphere for its plant ID.
"""),
    code("""
plots.plot_residuals_3d(d["plant_id"], d["measured_mm"], d["predicted_mm"], trait="diameter")
"""),
    md("""
## 5. Thickness (Figs. 12 and 13)
The same two figures for the rim thickness, measured from the side view only.
"""),
    code("""
t = pairs[pairs["trait"] == "thickness"]
plots.plot_along_id(t["plant_id"], t["measured_mm"], t["predicted_mm"], trait="thickness")
"""),
    code("""
plots.plot_residuals_3d(t["plant_id"], t["measured_mm"], t["predicted_mm"], trait="thickness")
"""),
    md("""
## 6. Is the error systematic?
**One sign? Growing with size?** `under_share` is the fraction of red spheres; `size_trend` is the
Spearman correlation of the residual with the measured value.
"""),
    code("""
stats.residual_summary(pairs)
"""),
    md("""
How to read it: `under_share` near 0.5 and `mean_residual_mm` near 0 mean no systematic sign; a
`size_trend` far from 0 (say |ρ| > 0.3 with many plants) means the error grows or shrinks with the head —
a scale error, which a Bland–Altman plot shows as a sloped cloud. `worst_plant` is the one to open in
`03_inference_to_point_clouds`.

## 7. Bland–Altman and the 1:1 plot
**Do the two methods agree within a tolerance?** The limits of agreement (bias ± 1.96 SD) say where
95 % of the differences fall.
"""),
    code("""
plots.plot_bland_altman(d["plant_id"], d["measured_mm"], d["predicted_mm"], trait="diameter")
"""),
    code("""
plots.plot_predicted_vs_measured(t["plant_id"], t["measured_mm"], t["predicted_mm"], trait="thickness",
                                 intervals=t["interval"])
"""),
    md("""
Everything above, and the same for the exact synthetic truth, is in `report.html`:
"""),
    code("""
print((Path(eval_dir) / "report.html").resolve())
"""),
]


# 06 interval statistics ------------------------------------------------------------------------

NB06 = [
    md("""
# 06 · Accuracy per size interval (the paper's Tables 4-5)

**Question.** Is sunkit as accurate on small heads as on large ones, and how do our numbers compare
with the paper's?

The paper splits the 100 plants by size: diameter < 17, 17-22, > 22 and thickness < 2.8, 2.8-4, > 4.
It prints "mm", but those edges only make sense as centimetres for sunflower heads, and its MAE then
matches its own relative statement (≈ 3 % of a head, ≈ 8 % of a rim). sunkit therefore reads the
paper's lengths as cm and shows them in mm, with default intervals 170/220 mm and 28/40 mm. A
plant's interval is decided by its measured (reference) value.
"""),
    params("""
n_plants = 3                          # the paper: 100
card = None                           # or a dataset card, e.g. "benchmark"; overrides n_plants, seed, image_scale
seed = 0
image_scale = 0.5
masks = "labels"
n_boot = 200
intervals = {"diameter": [170, 220], "thickness": [28, 40]}   # inner edges, mm
data_dir = "../runs/notebooks/06_intervals/data"
run_dir = "../runs/notebooks/06_intervals/measure"
"""),
    code(IMPORTS_DATA),
    code(DATA_CELL_CARD),
    code(MEASURE_CELL),
    md("""
## 1. How many plants fall in each interval?
**Is each row of the table backed by enough plants?** An R² over five plants is not a number to
compare.
"""),
    code("""
pairs = stats.pairs_table(plants, reference, intervals=intervals)
pairs.groupby(["trait", "interval"]).size().rename("n_plants")
"""),
    md("""
## 2. The interval table with bootstrap intervals
"""),
    code("""
metrics = stats.metrics_table(pairs, intervals=intervals, n_boot=n_boot, seed=seed)
metrics
"""),
    md("""
Within an interval the heads differ less in size, so R² (explained variance) is lower than overall
even at the same MAE: this range restriction is the likely reason why the paper's per-interval R²
(0.48-0.76) sits below its overall R² (0.93-0.95). Compare MAE and RMSE between intervals, not R². Empty intervals
have `n = 0` and blank metrics.

## 3. Ours beside the paper's
**Same order of magnitude?** The paper's blank cells are blank here too, and so are its columns for
intervals other than the defaults. Our data are synthetic and our reference is simulated, so this is
a sanity check of scale, not a replication.
"""),
    code("""
stats.compare_with_paper(metrics)
"""),
    md("""
## 4. Error distribution per interval
**Is the error of small heads larger or just noisier?** Each box is one interval; every plant is a
point (hover for its ID); the dashed line in each box is the mean (the interval's bias).
"""),
    code("""
for trait in ("diameter", "thickness"):
    sub = pairs[pairs["trait"] == trait]
    order = [iv.label for iv in stats.resolve_intervals(intervals)[trait]]
    plots.plot_interval_errors(sub["plant_id"], sub["error_mm"], sub["interval"], trait=trait, order=order).show()
"""),
]


NOTEBOOKS = {
    "00_quickstart.ipynb": NB00,
    "01_data_and_synthesis.ipynb": NB01,
    "02_train_segmentation.ipynb": NB02,
    "03_inference_to_point_clouds.ipynb": NB03,
    "04_measurement_dual_view.ipynb": NB04,
    "05_residual_analysis.ipynb": NB05,
    "06_interval_statistics.ipynb": NB06,
}


def main() -> None:
    for name, cells in NOTEBOOKS.items():
        nb = notebook(cells, stem=name)
        nbformat.validate(nb)
        nbformat.write(nb, HERE / name)


if __name__ == "__main__":
    main()
