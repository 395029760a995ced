"""Does the stated uncertainty hold? The share of plants whose reference lies within ±k·u.

A measurement run states a standard uncertainty per number (``plants.csv``: ``diameter_u_mm``,
``thickness_u_mm``; :mod:`sunkit.measure.uncertainty`). Against a reference (the exact truth of
synthetic plants, or calliper means) the share of plants with ``|value - reference| <= k·u`` is the
budget's coverage: about 95 % at ``k = 2`` for a well-sized budget of normal errors, much less when
``u`` is too small, 100 % when it is inflated. Lengths are in millimetres.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from sunkit.errors import ValidationError
from sunkit.stats.intervals import TRAITS

__all__ = ["uncertainty_coverage"]


def uncertainty_coverage(
    plants: pd.DataFrame,
    truth: pd.DataFrame,
    *,
    k: float = 2.0,
    traits: Sequence[str] = TRAITS,
) -> pd.DataFrame:
    """Per trait, the share of plants whose reference lies within ±k·u of the measured value.

    Parameters
    ----------
    plants : DataFrame
        One row per plant: ``plant_id``, ``<trait>_mm`` and ``<trait>_u_mm`` (``plants.csv``, mm).
    truth : DataFrame
        One row per plant: ``plant_id`` and ``<trait>_mm`` (``truth.csv`` or calliper means, mm).
    k : float, keyword-only
        Coverage factor (> 0).
    traits : sequence of str, keyword-only
        Traits to score (default ``diameter``, ``thickness``).

    Returns
    -------
    DataFrame
        One row per trait: ``trait``, ``k``, ``n`` (plants with a value, a finite u and a reference),
        ``n_within`` (of those, ``|value - reference| <= k·u``), ``coverage`` (``n_within / n``,
        NaN when ``n`` is 0), ``n_no_u`` (plants with a value and a reference but no finite u:
        not counted in ``n``) and ``median_u_mm``.

    Raises
    ------
    ValidationError
        A column is missing, ``k`` is not positive, or a table has a ``plant_id`` twice.

    Examples
    --------
    >>> plants = pd.DataFrame({"plant_id": ["a", "b"], "diameter_mm": [100.0, 110.0],
    ...                        "diameter_u_mm": [1.0, 1.0]})
    >>> truth = pd.DataFrame({"plant_id": ["a", "b"], "diameter_mm": [101.5, 104.0]})
    >>> uncertainty_coverage(plants, truth, traits=["diameter"])[["trait", "n", "n_within", "coverage"]]
          trait  n  n_within  coverage
    0  diameter  2         1       0.5
    """
    if not k > 0:
        raise ValidationError(f"uncertainty_coverage: k must be > 0, got {k}")
    for name, df, cols in (("plants", plants, [f"{t}_mm" for t in traits] + [f"{t}_u_mm" for t in traits]),
                           ("truth", truth, [f"{t}_mm" for t in traits])):
        missing = [c for c in ("plant_id", *cols) if c not in df.columns]
        if missing:
            raise ValidationError(f"uncertainty_coverage: {name} lacks column(s) {missing}; got {list(df.columns)}")
        ids = df["plant_id"].astype(str)
        if ids.duplicated().any():
            raise ValidationError(f"uncertainty_coverage: {name} has plant_id(s) twice: {ids[ids.duplicated()].tolist()[:5]}")
    ref = truth.assign(plant_id=truth["plant_id"].astype(str)).set_index("plant_id")
    got = plants.assign(plant_id=plants["plant_id"].astype(str)).set_index("plant_id")
    common = got.index.intersection(ref.index)
    rows = []
    for t in traits:
        value = pd.to_numeric(got.loc[common, f"{t}_mm"], errors="coerce").to_numpy(np.float64)
        u = pd.to_numeric(got.loc[common, f"{t}_u_mm"], errors="coerce").to_numpy(np.float64)
        r = pd.to_numeric(ref.loc[common, f"{t}_mm"], errors="coerce").to_numpy(np.float64)
        have = np.isfinite(value) & np.isfinite(r)
        scored = have & np.isfinite(u)
        within = scored & (np.abs(value - r) <= k * u)
        n = int(scored.sum())
        rows.append({
            "trait": t, "k": float(k), "n": n, "n_within": int(within.sum()),
            "coverage": float(within.sum() / n) if n else float("nan"),
            "n_no_u": int((have & ~np.isfinite(u)).sum()),
            "median_u_mm": float(np.median(u[scored])) if n else float("nan"),
        })
    return pd.DataFrame(rows)
