"""``sunkit evaluate``: agreement of a measurement run with the manual reference, as files.

The runner above :mod:`sunkit.stats` (the numbers) and :mod:`sunkit.report` (the HTML page).

Writes into ``out_dir``:

- ``metrics.csv``: the data contract's table (``trait, interval, n, r2, mae, rmse, bias, mape`` then
  ``ccc, loa_low, loa_high`` and bootstrap ``<metric>_ci_low/_ci_high`` columns);
- ``pairs.csv``: one row per plant and trait (measured, predicted, error, residual, interval);
- ``metrics_views.csv``: diameter agreement of the front view, the side view and the fusion, when
  ``plants.csv`` has the per-view columns;
- ``metrics_truth.csv``: the same table as ``metrics.csv`` against ``truth_csv`` (synthetic data only);
- ``evaluate.json``: inputs, options and package version;
- ``report.html``: the interactive figures, self-contained (plotly.js inline).
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import pandas as pd

import sunkit
from sunkit.io import read_measurements
from sunkit.report import write_report
from sunkit.stats.intervals import resolve_intervals
from sunkit.stats.tables import metrics_table, pairs_table, read_plants, view_table

__all__ = ["evaluate_run"]

logger = logging.getLogger(__name__)


def _json_interval(iv) -> dict:
    # strict JSON has no infinity: open ends are null
    d = iv.to_dict()
    for k in ("low_mm", "high_mm"):
        d[k] = d[k] if math.isfinite(d[k]) else None
    return d


def evaluate_run(
    plants_csv,
    measurements_csv,
    out_dir,
    *,
    intervals=None,
    truth_csv=None,
    n_boot: int = 1000,
    seed: int = 0,
    report: bool = True,
) -> pd.DataFrame:
    """Compare a run's per-plant predictions with the manual reference and write the metrics.

    Parameters
    ----------
    plants_csv : path
        ``plants.csv`` from ``sunkit measure``: ``plant_id, diameter_mm, thickness_mm`` (+ per-view
        columns and extras). Blank cells (failed plants) are left out of the metrics and counted in
        the report.
    measurements_csv : path
        Manual reference (data contract): read with :func:`sunkit.io.read_measurements`, the
        reference of a plant is the mean of its repeats.
    out_dir : path
        Output folder (created).
    intervals : mapping, optional, keyword-only
        ``trait -> edges (mm)`` or ``trait -> [Interval, ...]``; defaults diameter 170/220 mm,
        thickness 28/40 mm. A plant's interval is decided by its reference value.
    truth_csv : path, optional, keyword-only
        Exact synthetic values (``truth.csv`` from ``sunkit synth``); adds ``metrics_truth.csv`` and a
        section of the report.
    n_boot : int, keyword-only
        Bootstrap resamples for the CI columns (0 for none).
    seed : int, keyword-only
        Bootstrap seed.
    report : bool, keyword-only
        Write ``report.html``.

    Returns
    -------
    DataFrame
        The ``metrics.csv`` table: for diameter then thickness, the row ``overall`` and one row per
        interval; columns ``trait, interval, n, r2, mae, rmse, bias, mape`` (mm, mm, mm, %) then extras.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plants = read_plants(plants_csv)
    reference = read_measurements(measurements_csv)
    ivs = resolve_intervals(intervals)

    pairs = pairs_table(plants, reference, intervals=ivs)
    metrics = metrics_table(pairs, intervals=ivs, n_boot=n_boot, seed=seed)
    metrics.to_csv(out / "metrics.csv", index=False)
    pairs.to_csv(out / "pairs.csv", index=False)
    written = ["metrics.csv", "pairs.csv"]

    views = None
    if {"diameter_front_mm", "diameter_side_mm"} & set(plants.columns):
        views = view_table(plants, reference)
        views.to_csv(out / "metrics_views.csv", index=False)
        written.append("metrics_views.csv")

    truth_metrics = truth_pairs = None
    if truth_csv is not None:
        truth = read_plants(truth_csv)
        truth_pairs = pairs_table(plants, truth, intervals=ivs)
        truth_metrics = metrics_table(truth_pairs, intervals=ivs, n_boot=n_boot, seed=seed)
        truth_metrics.to_csv(out / "metrics_truth.csv", index=False)
        written.append("metrics_truth.csv")

    if report:
        write_report(
            out / "report.html", pairs=pairs, metrics=metrics, views=views,
            truth_pairs=truth_pairs, truth_metrics=truth_metrics,
            title=f"sunkit evaluation: {Path(plants_csv).name} vs {Path(measurements_csv).name}",
        )
        written.append("report.html")

    info = {
        "sunkit_version": sunkit.__version__,
        "plants_csv": str(Path(plants_csv).resolve()),
        "measurements_csv": str(Path(measurements_csv).resolve()),
        "truth_csv": None if truth_csv is None else str(Path(truth_csv).resolve()),
        "intervals": {t: [_json_interval(iv) for iv in v] for t, v in ivs.items()},
        "n_boot": n_boot,
        "seed": seed,
        "n_plants_predicted": int(len(plants)),
        "n_plants_reference": int(len(reference)),
        "files": written,
    }
    (out / "evaluate.json").write_text(json.dumps(info, indent=2, allow_nan=False) + "\n")
    logger.info("wrote %s to %s", ", ".join(written), out)
    return metrics
