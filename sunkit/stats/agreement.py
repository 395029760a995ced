"""Agreement between a measuring method and a reference: R², MAE, RMSE, bias, MAPE, CCC, Bland–Altman.

Sign conventions, used everywhere in sunkit:

- ``error = predicted - measured`` (mm). ``bias`` is the mean error, so a positive bias means sunkit
  over-estimates. The Bland–Altman difference is the same ``predicted - measured``.
- ``residual = measured - predicted`` (mm), the statistician's observed minus fitted, as in the paper's
  residual figures: a positive residual is an under-estimate.

Every metric takes ``measured`` (the reference, e.g. the mean of the manual repeats) first and
``predicted`` second, like scikit-learn's ``(y_true, y_pred)``. Where scikit-learn has the metric
(``r2_score``, ``mean_absolute_error``, ``root_mean_squared_error``,
``mean_absolute_percentage_error``) the number is the same for well-defined inputs; the differences are
documented per function (MAPE in percent, NaN instead of sklearn's forced finite values for undefined R²).

The kernels work along the last axis of 2-D arrays as well, which the bootstrap uses to evaluate
thousands of resamples at once.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np

from sunkit.errors import ValidationError

__all__ = [
    "as_pairs",
    "r2",
    "mae",
    "rmse",
    "bias",
    "mape",
    "ccc",
    "bland_altman",
    "BlandAltman",
    "agreement_metrics",
    "METRICS",
]

logger = logging.getLogger(__name__)

#: z value of the 95 % limits of agreement (Bland & Altman 1986).
LOA_Z = 1.96


def as_pairs(measured, predicted, *, drop_nan: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Validate and align a reference and a prediction.

    Parameters
    ----------
    measured, predicted : array_like, shape (N,)
        Reference and predicted values (mm). Any sequence or pandas Series of numbers.
    drop_nan : bool, keyword-only
        Drop pairs where either value is NaN (a failed measurement or a missing reference).

    Returns
    -------
    measured, predicted : ndarray, shape (M,), float64
        The aligned pairs, ``M <= N``.

    Raises
    ------
    ValidationError
        When the inputs are not 1-D, differ in length, or hold infinite values.
    """
    m = np.asarray(measured, dtype=np.float64)
    p = np.asarray(predicted, dtype=np.float64)
    if m.ndim != 1 or p.ndim != 1:
        raise ValidationError(f"measured and predicted: expected 1-D arrays, got shapes {m.shape} and {p.shape}")
    if m.shape != p.shape:
        raise ValidationError(
            f"measured and predicted: expected the same length, got {m.shape[0]} and {p.shape[0]}"
        )
    if np.isinf(m).any() or np.isinf(p).any():
        raise ValidationError("measured and predicted: expected finite values or NaN, got an infinite value")
    if drop_nan:
        keep = ~(np.isnan(m) | np.isnan(p))
        m, p = m[keep], p[keep]
    return m, p


# ----------------------------------------------------------------------------------------------
# kernels along the last axis (1-D -> scalar, 2-D (B, N) -> (B,))


def _r2(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    ss_res = np.sum((m - p) ** 2, axis=-1)
    ss_tot = np.sum((m - m.mean(axis=-1, keepdims=True)) ** 2, axis=-1)
    n = m.shape[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 1.0 - ss_res / ss_tot
    out = np.where((ss_tot > 0) & (n >= 2), out, np.nan)
    return out


def _mae(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    return np.mean(np.abs(p - m), axis=-1)


def _rmse(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((p - m) ** 2, axis=-1))


def _bias(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    return np.mean(p - m, axis=-1)


def _mape(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 100.0 * np.mean(np.abs(p - m) / np.abs(m), axis=-1)
    return np.where(np.all(m != 0, axis=-1), out, np.nan)


def _ccc(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    mm = m.mean(axis=-1, keepdims=True)
    pm = p.mean(axis=-1, keepdims=True)
    s_mp = np.mean((m - mm) * (p - pm), axis=-1)
    s_mm = np.mean((m - mm) ** 2, axis=-1)
    s_pp = np.mean((p - pm) ** 2, axis=-1)
    denom = s_mm + s_pp + (mm[..., 0] - pm[..., 0]) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 2.0 * s_mp / denom
    return np.where((denom > 0) & (m.shape[-1] >= 2), out, np.nan)


def _empty_nan(kernel):
    def wrapped(m: np.ndarray, p: np.ndarray) -> np.ndarray:
        if m.shape[-1] == 0:
            return np.full(m.shape[:-1], np.nan)
        return kernel(m, p)

    wrapped.__name__ = kernel.__name__
    return wrapped


#: name -> vectorised kernel ``f(measured, predicted)`` along the last axis; NaN where undefined.
METRICS = {
    "r2": _empty_nan(_r2),
    "mae": _empty_nan(_mae),
    "rmse": _empty_nan(_rmse),
    "bias": _empty_nan(_bias),
    "mape": _empty_nan(_mape),
    "ccc": _empty_nan(_ccc),
}


def _scalar(name: str, measured, predicted) -> float:
    m, p = as_pairs(measured, predicted)
    return float(METRICS[name](m, p))


# ----------------------------------------------------------------------------------------------
# public scalar metrics


def r2(measured, predicted) -> float:
    """Coefficient of determination of ``predicted`` against the reference mean.

    ``1 - sum((measured - predicted)**2) / sum((measured - mean(measured))**2)``, equal to
    ``sklearn.metrics.r2_score(measured, predicted)``. Pairs with a NaN are dropped.

    Parameters
    ----------
    measured, predicted : array_like, shape (N,)
        Reference and predicted values (mm).

    Returns
    -------
    float
        R² (dimensionless, at most 1, may be negative). NaN with fewer than 2 pairs or a constant
        reference, where scikit-learn would return a forced 1.0/0.0 or warn.

    Examples
    --------
    >>> r2([1.0, 2.0, 3.0], [1.0, 2.0, 4.0])
    0.5
    """
    return _scalar("r2", measured, predicted)


def mae(measured, predicted) -> float:
    """Mean absolute error ``mean(|predicted - measured|)`` in the inputs' unit (mm).

    Equal to ``sklearn.metrics.mean_absolute_error``. NaN for no pairs.

    Examples
    --------
    >>> mae([10.0, 20.0], [11.0, 17.0])
    2.0
    """
    return _scalar("mae", measured, predicted)


def rmse(measured, predicted) -> float:
    """Root mean squared error ``sqrt(mean((predicted - measured)**2))`` (mm).

    Equal to ``sklearn.metrics.root_mean_squared_error``. NaN for no pairs.

    Examples
    --------
    >>> rmse([0.0, 0.0], [3.0, -3.0])
    3.0
    """
    return _scalar("rmse", measured, predicted)


def bias(measured, predicted) -> float:
    """Mean error ``mean(predicted - measured)`` (mm); positive means over-estimation.

    Equal to the Bland–Altman bias. NaN for no pairs.

    Examples
    --------
    >>> bias([10.0, 20.0], [11.0, 17.0])
    -1.0
    """
    return _scalar("bias", measured, predicted)


def mape(measured, predicted) -> float:
    """Mean absolute percentage error ``100 * mean(|predicted - measured| / |measured|)`` (%).

    ``100 *`` ``sklearn.metrics.mean_absolute_percentage_error`` (which returns a fraction). NaN for
    no pairs or when a reference value is 0 (sklearn would divide by machine epsilon instead).

    Examples
    --------
    >>> round(mape([100.0, 200.0], [110.0, 190.0]), 6)
    7.5
    """
    return _scalar("mape", measured, predicted)


def ccc(measured, predicted) -> float:
    """Lin's concordance correlation coefficient (Lin 1989).

    ``2 s_mp / (s_m² + s_p² + (mean_m - mean_p)²)`` with population (1/N) moments; it is Pearson's r
    times a bias-correction factor, so it is 1 only on the 1:1 line. scikit-learn has no equivalent.

    Returns
    -------
    float
        CCC in [-1, 1]; NaN with fewer than 2 pairs or when both series are the same constant.

    Examples
    --------
    >>> ccc([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    1.0
    """
    return _scalar("ccc", measured, predicted)


@dataclass(frozen=True)
class BlandAltman:
    """Bland–Altman agreement of ``predicted`` with ``measured``; all values in mm.

    Attributes
    ----------
    n : int
        Number of pairs.
    bias_mm : float
        Mean difference ``mean(predicted - measured)``.
    sd_mm : float
        Sample standard deviation (ddof=1) of the differences.
    loa_low_mm, loa_high_mm : float
        95 % limits of agreement ``bias -/+ 1.96 sd``.
    """

    n: int
    bias_mm: float
    sd_mm: float
    loa_low_mm: float
    loa_high_mm: float

    def to_dict(self) -> dict:
        """One table row."""
        return asdict(self)


def bland_altman(measured, predicted, *, z: float = LOA_Z) -> BlandAltman:
    """Bland–Altman bias and limits of agreement.

    Parameters
    ----------
    measured, predicted : array_like, shape (N,)
        Reference and predicted values (mm); pairs with a NaN are dropped.
    z : float, keyword-only
        Multiplier of the standard deviation (1.96 for 95 % limits).

    Returns
    -------
    BlandAltman
        NaN fields when there are too few pairs (bias needs 1, the limits 2).

    Examples
    --------
    >>> bland_altman([10.0, 20.0, 30.0], [12.0, 22.0, 32.0]).bias_mm
    2.0
    """
    m, p = as_pairs(measured, predicted)
    d = p - m
    n = int(d.size)
    b = float(d.mean()) if n else float("nan")
    sd = float(d.std(ddof=1)) if n >= 2 else float("nan")
    return BlandAltman(n=n, bias_mm=b, sd_mm=sd, loa_low_mm=b - z * sd, loa_high_mm=b + z * sd)


def agreement_metrics(measured, predicted) -> dict[str, float]:
    """Every agreement number for one set of pairs, as one table row.

    Returns
    -------
    dict
        ``n, r2, mae, rmse, bias, mape, ccc, loa_low, loa_high`` (mae, rmse, bias, loa in mm; mape in %).
    """
    m, p = as_pairs(measured, predicted)
    row: dict[str, float] = {"n": int(m.size)}
    for name in ("r2", "mae", "rmse", "bias", "mape", "ccc"):
        row[name] = float(METRICS[name](m, p))
    ba = bland_altman(m, p)
    row["loa_low"] = ba.loa_low_mm
    row["loa_high"] = ba.loa_high_mm
    return row
