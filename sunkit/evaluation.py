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
- ``report.html``: the run (from ``provenance.json`` beside ``plants_csv``), the tables, per-plant flags and
  capture thumbnails, and the interactive figures, self-contained (plotly.js inline).
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import pandas as pd

import sunkit
from sunkit.errors import ManifestError
from sunkit.io import read_measurements
from sunkit.report import write_report
from sunkit.stats.intervals import resolve_intervals
from sunkit.stats.tables import metrics_table, pairs_table, read_plants, view_table

__all__ = ["MIN_R2_PAIRS", "check_plants_match", "evaluate_run", "format_summary"]

logger = logging.getLogger(__name__)

MIN_R2_PAIRS = 3
"""Below this many pairs a summary prints ``R2 n/a`` instead of a coefficient of determination."""


def _json_interval(iv) -> dict:
    # strict JSON has no infinity: open ends are null
    d = iv.to_dict()
    for k in ("low_mm", "high_mm"):
        d[k] = d[k] if math.isfinite(d[k]) else None
    return d


def check_plants_match(predicted: pd.DataFrame, reference: pd.DataFrame, *, predicted_name: str,
                       reference_name: str) -> int:
    """How many plant IDs two tables share; an error naming both files when they share none.

    Parameters
    ----------
    predicted, reference : DataFrame
        Tables with a ``plant_id`` column (str), e.g. ``plants.csv`` and ``measurements.csv``.
    predicted_name, reference_name : str, keyword-only
        Their file names, for the message.

    Returns
    -------
    int
        The number of plant IDs present in both (at least 1).

    Raises
    ------
    ManifestError
        No plant ID is in both. When some would match with their leading zeros removed (``"017"``
        and ``"17"``), the message says so: IDs are compared as text, exactly.
    """
    ours = {str(p).strip() for p in predicted["plant_id"]}
    theirs = {str(p).strip() for p in reference["plant_id"]}
    shared = ours & theirs
    if shared:
        return len(shared)

    def _unpadded(ids: set[str]) -> dict[str, str]:
        return {p.lstrip("0") or "0": p for p in ids}

    a, b = _unpadded(ours), _unpadded(theirs)
    near = sorted(set(a) & set(b))
    if near:
        k = near[0]
        hint = (f"{len(near)} would match without their leading zeros (e.g. {a[k]!r} in {predicted_name} vs "
                f"{b[k]!r} in {reference_name}); plant IDs are compared as text, so write them the same way "
                "in both files (a spreadsheet may have dropped the zeros)")
    else:
        hint = (f"e.g. {sorted(ours)[0] if ours else 'none'!r} vs {sorted(theirs)[0] if theirs else 'none'!r}; "
                "plant IDs are compared as text, exactly ('017' is not '17')")
    raise ManifestError(f"{predicted_name} and {reference_name} share no plant_id ({len(ours)} vs {len(theirs)} "
                        f"plants): {hint}")


def format_summary(metrics: pd.DataFrame) -> list[str]:
    """One line per trait of the ``overall`` rows of a metrics table, for a terminal.

    Parameters
    ----------
    metrics : DataFrame
        The :func:`evaluate_run` table (``trait, interval, n, r2, mae, rmse, mape``; mm and %).

    Returns
    -------
    list of str
        ``"diameter  n= 12  R2=0.9812  MAE=1.20 mm  RMSE=1.51 mm  MAPE=0.72 %"``; with fewer than
        :data:`MIN_R2_PAIRS` pairs (or an undefined R2, a constant reference) ``R2 n/a (n<3)`` stands in
        for the coefficient, never ``nan``.
    """
    lines = []
    for r in metrics[metrics["interval"] == "overall"].itertuples():
        n = int(r.n)
        if n < MIN_R2_PAIRS:
            r2 = f"R2 n/a (n<{MIN_R2_PAIRS})"
        elif not math.isfinite(r.r2):
            r2 = "R2 n/a (constant reference)"
        else:
            r2 = f"R2={r.r2:.4f}"

        def _mm(v: float, unit: str) -> str:
            return f"{v:.2f} {unit}" if math.isfinite(v) else "n/a"

        lines.append(f"{r.trait:9s} n={n:3d}  {r2}  MAE={_mm(r.mae, 'mm')}  RMSE={_mm(r.rmse, 'mm')}  "
                     f"MAPE={_mm(r.mape, '%')}")
    return lines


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

    Raises
    ------
    ManifestError
        ``plants_csv`` shares no plant ID with ``measurements_csv`` (or ``truth_csv``); nothing is
        written (see :func:`check_plants_match`).
    """
    out = Path(out_dir)
    plants = read_plants(plants_csv)
    reference = read_measurements(measurements_csv)
    check_plants_match(plants, reference, predicted_name=str(plants_csv), reference_name=str(measurements_csv))
    truth = None
    if truth_csv is not None:
        truth = read_plants(truth_csv)
        check_plants_match(plants, truth, predicted_name=str(plants_csv), reference_name=str(truth_csv))
    ivs = resolve_intervals(intervals)
    out.mkdir(parents=True, exist_ok=True)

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
    if truth is not None:
        truth_pairs = pairs_table(plants, truth, intervals=ivs)
        truth_metrics = metrics_table(truth_pairs, intervals=ivs, n_boot=n_boot, seed=seed)
        truth_metrics.to_csv(out / "metrics_truth.csv", index=False)
        written.append("metrics_truth.csv")

    if report:
        write_report(
            out / "report.html", pairs=pairs, metrics=metrics, views=views,
            truth_pairs=truth_pairs, truth_metrics=truth_metrics, plants=plants, run_dir=Path(plants_csv).parent,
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
