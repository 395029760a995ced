"""``make demo``: the main job end to end on the embedded demo card.

1. the demo dataset (regenerated from ``data_manifests/demo.yaml`` when missing, checksum verified);
2. segmentation masks from the shipped MBLA-YOLO weights (label polygons when no weights are shipped,
   said so in the summary: nothing is faked);
3. point-cloud measurement of every capture and dual-view fusion per plant;
4. agreement with the manual reference measurements (metrics.csv, report.html), and how often the
   truth lies within ±2 standard uncertainties of each plant's numbers.
"""

from __future__ import annotations

import logging
from pathlib import Path

from sunkit.batch import run_measure
from sunkit.datasets import build_dataset, load_card, verify_dataset
from sunkit.errors import ValidationError
from sunkit.evaluation import evaluate_run
from sunkit.seg.weights import DEFAULT_EDGE_WEIGHTS, DEFAULT_WEIGHTS
from sunkit.stats import read_plants, uncertainty_coverage

__all__ = ["run_demo"]

log = logging.getLogger(__name__)


def run_demo(out_dir: str | Path, *, data_dir: str | Path = "data/demo", progress: bool = True) -> str:
    """Run the demo and return a short human-readable summary (where the files are, key numbers).

    Parameters
    ----------
    out_dir : str or Path
        Output folder (views.csv, plants.csv, metrics.csv, report.html; ``oracle_labels/`` when the
        model measured).
    data_dir : str or Path, keyword-only
        The demo dataset (built from its card when missing).
    progress : bool, keyword-only
        Show progress bars.

    Returns
    -------
    str
        Summary lines: dataset, mask source, captures measured, agreement per trait (mm, %), and the
        share of plants whose truth lies within ±2u (:func:`sunkit.stats.uncertainty_coverage`).
    """

    out_dir, data_dir = Path(out_dir), Path(data_dir)
    card = load_card("demo")
    lines = []
    if (data_dir / "samples.csv").is_file():
        try:
            verify_dataset(data_dir, card)
            lines.append(f"dataset   {data_dir} (verified against {Path(card.source).name})")
        except ValidationError as e:
            raise ValidationError(f"{e}; delete {data_dir} to regenerate it") from None
    else:
        build_dataset(card, data_dir, progress=progress)
        lines.append(f"dataset   {data_dir} (generated from {Path(card.source).name}, verified)")
    weights = DEFAULT_WEIGHTS
    masks = "model" if weights.is_file() else "labels"
    if masks == "labels":
        lines.append(f"masks     label polygons (no shipped weights at {weights})")
    else:
        edge = f", disc edge {DEFAULT_EDGE_WEIGHTS.name}" if DEFAULT_EDGE_WEIGHTS.is_file() else ""
        lines.append(f"masks     MBLA-YOLO ({weights.name}{edge})")
    views, plants = run_measure(
        data_dir / "samples.csv", out_dir, masks=masks, weights=weights if masks == "model" else None,
        fuse="front", progress=progress,
    )
    n_failed = int((views["status"] != "ok").sum())
    lines.append(f"measured  {len(views)} captures ({n_failed} failed), {len(plants)} plants")
    metrics = evaluate_run(out_dir / "plants.csv", data_dir / "measurements.csv", out_dir,
                           truth_csv=data_dir / "truth.csv")
    for r in metrics[metrics["interval"] == "overall"].itertuples():
        lines.append(f"{r.trait:9s} n={r.n}  MAE={r.mae:.2f} mm  MAPE={r.mape:.2f} %  R2={r.r2:.3f}")
    lines.append(_coverage_line(out_dir / "plants.csv", data_dir / "truth.csv")
                 + (" (a model's masks: the budget's boundary terms carry the model's outline error)" if masks == "model" else ""))
    lines.append(f"files     {out_dir}/views.csv plants.csv metrics.csv report.html")
    if masks == "model":
        # the same chain on the label polygons (oracle segmentation), to separate the model's error
        # from the geometry's
        oracle = out_dir / "oracle_labels"
        run_measure(data_dir / "samples.csv", oracle, masks="labels", fuse="front", progress=progress)
        om = evaluate_run(oracle / "plants.csv", data_dir / "measurements.csv", oracle, truth_csv=data_dir / "truth.csv")
        lines.append("oracle    the same chain on label masks (segmentation error removed):")
        for r in om[om["interval"] == "overall"].itertuples():
            lines.append(f"{r.trait:9s} n={r.n}  MAE={r.mae:.2f} mm  MAPE={r.mape:.2f} %  R2={r.r2:.3f}")
        lines.append(_coverage_line(oracle / "plants.csv", data_dir / "truth.csv"))
        lines.append(f"files     {oracle}/")
    return "\n".join(lines)


def _coverage_line(plants_csv: Path, truth_csv: Path) -> str:
    """One summary line: per trait, the share of plants whose truth lies within ±2u of the value."""
    cov = uncertainty_coverage(read_plants(plants_csv), read_plants(truth_csv), k=2.0)
    parts = [f"{r.trait} {100 * r.coverage:.1f} % of {r.n}" for r in cov.itertuples()]
    return "truth ±2u " + ", ".join(parts)
