"""Tidy tables: per-plant pairs and agreement per trait and size interval.

``read_plants`` reads a run's ``plants.csv`` (or a ``truth.csv``);
``pairs_table`` joins predictions with the reference into one long table (one row per plant and trait);
``metrics_table`` turns it into the metrics rows of ``metrics.csv``: for each trait the row ``overall``
and one row per interval, columns ``trait, interval, n, r2, mae, rmse, bias, mape`` then the extras
``ccc, loa_low, loa_high`` (and ``<metric>_ci_low/_ci_high`` with a bootstrap).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from sunkit.errors import DataFileError, ValidationError
from sunkit.stats.agreement import agreement_metrics
from sunkit.stats.bootstrap import bootstrap_metrics
from sunkit.stats.intervals import TRAITS, Interval, assign_intervals, resolve_intervals

__all__ = ["CONTRACT_COLUMNS", "read_plants", "pairs_table", "interval_table", "metrics_table", "view_table", "residual_summary"]

logger = logging.getLogger(__name__)

#: the metrics.csv columns fixed by the data contract, in order
CONTRACT_COLUMNS = ("trait", "interval", "n", "r2", "mae", "rmse", "bias", "mape")
_EXTRA_COLUMNS = ("ccc", "loa_low", "loa_high")
OVERALL = "overall"


def _require(df: pd.DataFrame, columns: Sequence[str], what: str) -> None:
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ValidationError(f"{what}: missing column(s) {missing}; got columns {list(df.columns)}")


def read_plants(path) -> pd.DataFrame:
    """Read a ``plants.csv`` (or ``truth.csv``): ``plant_id`` as str, numbers as float, blanks NaN.

    Parameters
    ----------
    path : str or PathLike
        The CSV (``plant_id, diameter_mm, thickness_mm``, ...; lengths in mm).

    Returns
    -------
    DataFrame
        One row per plant, the file's columns.

    Raises
    ------
    DataFileError
        When the file is missing or unreadable.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"{path}: file not found (expected a plants.csv with plant_id, diameter_mm, ...)")
    try:
        df = pd.read_csv(path, dtype={"plant_id": str}, keep_default_na=True)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise DataFileError(f"{path}: cannot read as CSV ({exc})") from exc
    return df


def pairs_table(
    predicted: pd.DataFrame,
    reference: pd.DataFrame,
    *,
    traits: Sequence[str] = TRAITS,
    intervals=None,
) -> pd.DataFrame:
    """Join predictions and reference per plant into a long, tidy table.

    Parameters
    ----------
    predicted : DataFrame
        One row per plant: ``plant_id`` and ``<trait>_mm`` columns (``plants.csv``).
    reference : DataFrame
        One row per plant: ``plant_id`` and ``<trait>_mm`` (e.g. :func:`sunkit.io.read_measurements`,
        the mean of the manual repeats, or ``truth.csv``).
    traits : sequence of str, keyword-only
        Traits to pair; each needs ``<trait>_mm`` in both tables.
    intervals : mapping, optional, keyword-only
        As :func:`sunkit.stats.intervals.resolve_intervals`; decides the ``interval`` column from the
        reference value.

    Returns
    -------
    DataFrame
        Columns ``plant_id, trait, measured_mm, predicted_mm, error_mm (predicted - measured),
        residual_mm (measured - predicted), interval``; one row per plant present in both tables and
        trait, NaN where a value is missing (a failed measurement stays visible as a row).
    """
    cols = [f"{t}_mm" for t in traits]
    _require(predicted, ["plant_id", *cols], "predictions (plants.csv)")
    _require(reference, ["plant_id", *cols], "reference (measurements)")
    pred = predicted.assign(plant_id=predicted["plant_id"].astype(str))
    ref = reference.assign(plant_id=reference["plant_id"].astype(str))
    for name, df in (("predictions", pred), ("reference", ref)):
        dup = df["plant_id"][df["plant_id"].duplicated()].unique().tolist()
        if dup:
            raise ValidationError(f"{name}: expected one row per plant_id, got duplicates {dup[:5]}")
    joined = pred[["plant_id", *cols]].merge(
        ref[["plant_id", *cols]], on="plant_id", how="inner", suffixes=("_pred", "_ref")
    )
    only_pred = sorted(set(pred["plant_id"]) - set(ref["plant_id"]))
    if only_pred:
        logger.warning("%d predicted plant(s) have no reference and are left out: %s", len(only_pred), only_pred[:5])
    only_ref = sorted(set(ref["plant_id"]) - set(pred["plant_id"]))
    if only_ref:
        logger.warning("%d reference plant(s) have no prediction and are left out: %s", len(only_ref), only_ref[:5])
    ivs = resolve_intervals(intervals)
    parts = []
    for t in traits:
        m = pd.to_numeric(joined[f"{t}_mm_ref"], errors="coerce").to_numpy(dtype=np.float64)
        p = pd.to_numeric(joined[f"{t}_mm_pred"], errors="coerce").to_numpy(dtype=np.float64)
        parts.append(
            pd.DataFrame(
                {
                    "plant_id": joined["plant_id"].to_numpy(),
                    "trait": t,
                    "measured_mm": m,
                    "predicted_mm": p,
                    "error_mm": p - m,
                    "residual_mm": m - p,
                    "interval": assign_intervals(m, ivs.get(t, ())),
                }
            )
        )
    if not parts:
        return pd.DataFrame(columns=["plant_id", "trait", "measured_mm", "predicted_mm", "error_mm",
                                     "residual_mm", "interval"])
    return pd.concat(parts, ignore_index=True)


def _row(trait: str, label: str, m: np.ndarray, p: np.ndarray, *, n_boot: int, level: float,
         seed: int | None, ci_metrics: Sequence[str]) -> dict:
    row = {"trait": trait, "interval": label, **agreement_metrics(m, p)}
    if n_boot > 0:
        cis = bootstrap_metrics(m, p, metrics=ci_metrics, n_boot=n_boot, level=level, seed=seed)
        for name, ci in cis.items():
            row[f"{name}_ci_low"] = ci.low
            row[f"{name}_ci_high"] = ci.high
    return row


def interval_table(
    measured,
    predicted,
    *,
    trait: str,
    intervals: Sequence[Interval] | Sequence[float] | None = None,
    n_boot: int = 0,
    level: float = 0.95,
    seed: int | None = 0,
    ci_metrics: Sequence[str] = ("r2", "mae", "rmse"),
) -> pd.DataFrame:
    """Agreement of one trait overall and per size interval.

    Parameters
    ----------
    measured, predicted : array_like, shape (N,)
        Reference and predicted values (mm); pairs with a NaN are left out of every row.
    trait : str, keyword-only
        Trait name written in the ``trait`` column; also picks the default intervals.
    intervals : sequence of Interval or of edges (mm), optional, keyword-only
        Defaults to :data:`sunkit.stats.intervals.DEFAULT_INTERVALS` for ``trait`` (none for an
        unknown trait).
    n_boot : int, keyword-only
        Bootstrap resamples per row for ``<metric>_ci_low/_ci_high`` columns; 0 for none.
    level, seed : keyword-only
        Bootstrap coverage and seed (each row uses the same seed).
    ci_metrics : sequence of str, keyword-only
        Metrics that get bootstrap columns.

    Returns
    -------
    DataFrame
        Rows ``overall`` then each interval (kept with ``n = 0`` and NaN metrics when empty); columns
        ``trait, interval, n, r2, mae, rmse, bias, mape, ccc, loa_low, loa_high`` (+ CI columns).

    Examples
    --------
    >>> t = interval_table([150, 180, 200, 230], [152, 178, 203, 229], trait="diameter")
    >>> t[["interval", "n"]].values.tolist()
    [['overall', 4], ['<170', 1], ['170-220', 2], ['>220', 1]]
    """
    m = np.asarray(measured, dtype=np.float64)
    p = np.asarray(predicted, dtype=np.float64)
    ivs = resolve_intervals(None if intervals is None else {trait: intervals}).get(trait, ())
    keep = ~(np.isnan(m) | np.isnan(p))
    m, p = m[keep], p[keep]
    kw = dict(n_boot=n_boot, level=level, seed=seed, ci_metrics=ci_metrics)
    rows = [_row(trait, OVERALL, m, p, **kw)]
    labels = assign_intervals(m, ivs)
    for iv in ivs:
        sel = labels == iv.label
        rows.append(_row(trait, iv.label, m[sel], p[sel], **kw))
    df = pd.DataFrame(rows)
    df["n"] = df["n"].astype(int)
    return df


def metrics_table(
    pairs: pd.DataFrame,
    *,
    traits: Sequence[str] | None = None,
    intervals=None,
    n_boot: int = 0,
    level: float = 0.95,
    seed: int | None = 0,
    ci_metrics: Sequence[str] = ("r2", "mae", "rmse"),
) -> pd.DataFrame:
    """``metrics.csv`` rows from a :func:`pairs_table`.

    Parameters
    ----------
    pairs : DataFrame
        Output of :func:`pairs_table` (needs ``trait, measured_mm, predicted_mm``).
    traits : sequence of str, optional, keyword-only
        Traits in output order; defaults to the traits in ``pairs`` in :data:`TRAITS` order.
    intervals, n_boot, level, seed, ci_metrics : keyword-only
        As :func:`interval_table`.

    Returns
    -------
    DataFrame
        The contract columns ``trait, interval, n, r2, mae, rmse, bias, mape`` first, then extras.
    """
    _require(pairs, ["trait", "measured_mm", "predicted_mm"], "pairs")
    present = list(dict.fromkeys(pairs["trait"]))
    if traits is None:
        traits = [t for t in TRAITS if t in present] + [t for t in present if t not in TRAITS]
    ivs = resolve_intervals(intervals)
    tables = []
    for t in traits:
        sub = pairs[pairs["trait"] == t]
        tables.append(
            interval_table(
                sub["measured_mm"], sub["predicted_mm"], trait=t, intervals=ivs.get(t, ()),
                n_boot=n_boot, level=level, seed=seed, ci_metrics=ci_metrics,
            )
        )
    if not tables:
        return pd.DataFrame(columns=[*CONTRACT_COLUMNS, *_EXTRA_COLUMNS])
    df = pd.concat(tables, ignore_index=True)
    extras = [c for c in df.columns if c not in CONTRACT_COLUMNS]
    return df[[*CONTRACT_COLUMNS, *extras]]


def view_table(predicted: pd.DataFrame, reference: pd.DataFrame) -> pd.DataFrame:
    """Diameter agreement of the front view, the side view and their fusion (overall rows).

    Parameters
    ----------
    predicted : DataFrame
        ``plants.csv``: ``plant_id, diameter_mm`` and, when present, ``diameter_front_mm``,
        ``diameter_side_mm``.
    reference : DataFrame
        ``plant_id, diameter_mm``.

    Returns
    -------
    DataFrame
        One row per available source (``front``, ``side``, ``fused``): ``source, n, r2, mae, rmse,
        bias, mape, ccc, loa_low, loa_high``.
    """
    _require(predicted, ["plant_id", "diameter_mm"], "predictions (plants.csv)")
    _require(reference, ["plant_id", "diameter_mm"], "reference (measurements)")
    pred = predicted.assign(plant_id=predicted["plant_id"].astype(str))
    ref = reference.assign(plant_id=reference["plant_id"].astype(str))[["plant_id", "diameter_mm"]]
    joined = pred.merge(ref, on="plant_id", how="inner", suffixes=("", "_ref"))
    rows = []
    for source, col in (("front", "diameter_front_mm"), ("side", "diameter_side_mm"), ("fused", "diameter_mm")):
        if col not in joined.columns:
            continue
        p = pd.to_numeric(joined[col], errors="coerce").to_numpy(dtype=np.float64)
        m = joined["diameter_mm_ref"].to_numpy(dtype=np.float64)
        rows.append({"source": source, **agreement_metrics(m, p)})
    return pd.DataFrame(rows)


def residual_summary(pairs: pd.DataFrame) -> pd.DataFrame:
    """How the residuals ``measured - predicted`` of each trait are distributed.

    Parameters
    ----------
    pairs : DataFrame
        :func:`pairs_table` output.

    Returns
    -------
    DataFrame
        One row per trait: ``trait, n, mean_residual_mm, sd_residual_mm, under_share`` (fraction of plants
        with residual > 0, the red spheres), ``over_share`` (residual < 0), ``max_abs_residual_mm``,
        ``worst_plant`` and ``size_trend`` (Spearman correlation of the residual with the measured
        value: near 0 when the error does not grow or shrink with head size; NaN below 3 plants).
    """
    from scipy.stats import spearmanr  # scipy.stats is slow to import: only for this summary

    _require(pairs, ["plant_id", "trait", "residual_mm", "measured_mm"], "pairs")
    rows = []
    for trait in dict.fromkeys(pairs["trait"]):
        sub = pairs[(pairs["trait"] == trait) & pairs["residual_mm"].notna() & pairs["measured_mm"].notna()]
        r = sub["residual_mm"].to_numpy(dtype=np.float64)
        n = int(r.size)
        trend = float("nan")
        if n >= 3 and np.ptp(r) > 0 and np.ptp(sub["measured_mm"].to_numpy()) > 0:
            trend = float(spearmanr(sub["measured_mm"], r).statistic)
        worst = sub["plant_id"].iloc[int(np.argmax(np.abs(r)))] if n else ""
        rows.append({
            "trait": trait, "n": n,
            "mean_residual_mm": float(r.mean()) if n else float("nan"),
            "sd_residual_mm": float(r.std(ddof=1)) if n >= 2 else float("nan"),
            "under_share": float(np.mean(r > 0)) if n else float("nan"),
            "over_share": float(np.mean(r < 0)) if n else float("nan"),
            "max_abs_residual_mm": float(np.abs(r).max()) if n else float("nan"),
            "worst_plant": worst,
            "size_trend": trend,
        })
    return pd.DataFrame(rows)
