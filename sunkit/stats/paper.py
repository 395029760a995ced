"""The paper's measurement results (Tables 4-5) for side-by-side comparison, never for tuning.

Source: Agriculture 2025, 15(21), 2180, Tables 4-5: 100 plants, measured = mean of the manual
repeats. The paper prints "mm", but its interval edges (17, 22 for diameter;
2.8, 4 for thickness) only make sense as centimetres for sunflower heads, and its MAE then matches
its own relative statement (diameter MAE about 3 % of a typical head, thickness about 8 % of a rim).
sunkit therefore reads the printed numbers as cm and reports them in mm (x 10); the printed value is
kept in ``*_printed`` columns. Blank cells of the paper are NaN.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["PAPER_CM_TO_MM", "paper_measurement_table", "compare_with_paper"]

#: factor from the paper's printed length unit (read as cm) to mm
PAPER_CM_TO_MM = 10.0

_NAN = np.nan
# trait, interval (sunkit label, mm), r2, mae, rmse as printed (cm)
_ROWS = (
    ("diameter", "overall", 0.95, 0.64, 0.69),
    ("diameter", ">220", 0.76, 0.578, 0.631),
    ("diameter", "170-220", _NAN, _NAN, 0.74),
    ("diameter", "<170", 0.742, _NAN, _NAN),
    ("thickness", "overall", 0.926, 0.27, 0.28),
    ("thickness", "<28", 0.484, _NAN, _NAN),
    ("thickness", "28-40", 0.71, _NAN, _NAN),
    ("thickness", ">40", 0.65, _NAN, _NAN),
)


def paper_measurement_table() -> pd.DataFrame:
    """The paper's Tables 4-5.

    Returns
    -------
    DataFrame
        Columns ``trait, interval, r2, mae_mm, rmse_mm, mae_printed, rmse_printed``; interval labels
        in sunkit's mm convention (``>220`` for the paper's ``> 22``).
    """
    df = pd.DataFrame(_ROWS, columns=["trait", "interval", "r2", "mae_printed", "rmse_printed"])
    df["mae_mm"] = df["mae_printed"] * PAPER_CM_TO_MM
    df["rmse_mm"] = df["rmse_printed"] * PAPER_CM_TO_MM
    return df[["trait", "interval", "r2", "mae_mm", "rmse_mm", "mae_printed", "rmse_printed"]]


def compare_with_paper(metrics: pd.DataFrame) -> pd.DataFrame:
    """sunkit's metrics beside the paper's, row by row.

    Parameters
    ----------
    metrics : DataFrame
        A ``metrics.csv`` table (``trait, interval, n, r2, mae, rmse``) with the default intervals.

    Returns
    -------
    DataFrame
        ``trait, interval, n, r2, r2_paper, mae_mm, mae_mm_paper, rmse_mm, rmse_mm_paper`` in the order of
        ``metrics``; NaN where the paper gives no number or where an interval is not in ``metrics``.
    """
    ours = metrics[["trait", "interval", "n", "r2", "mae", "rmse"]].rename(
        columns={"mae": "mae_mm", "rmse": "rmse_mm"}
    )
    paper = paper_measurement_table()[["trait", "interval", "r2", "mae_mm", "rmse_mm"]]
    joined = ours.merge(paper, on=["trait", "interval"], how="left", suffixes=("", "_paper"))
    return joined[["trait", "interval", "n", "r2", "r2_paper", "mae_mm", "mae_mm_paper", "rmse_mm", "rmse_mm_paper"]]
