"""Robust statistics of fit residuals: the MAD scale and Tukey's biweight.

The surface fits (:mod:`sunkit.cloud.height_surface`, :mod:`sunkit.cloud.cylinder`) are iteratively
reweighted least squares: each round estimates the residuals' scale from their median absolute
deviation and down-weights residuals beyond a few scales with Tukey's biweight. Residuals are in
millimetres; every scale returned is in their unit.
"""

from __future__ import annotations

import numpy as np

from sunkit.cloud.fastnp import median

__all__ = ["robust_scale", "robust_scale_about_zero", "tukey_weights"]


def robust_scale(residuals: np.ndarray) -> float:
    """Normal-consistent median absolute deviation (1.4826 x MAD) of residuals, in their unit.

    Parameters
    ----------
    residuals : (N,) float
        Any unit (mm for the fits); N = 0 gives 0.

    Returns
    -------
    float
        The scale about the residuals' median.
    """
    r = np.asarray(residuals, dtype=np.float64)
    if r.size == 0:
        return 0.0
    return float(1.4826 * median(np.abs(r - median(r))))


def robust_scale_about_zero(residuals: np.ndarray) -> float:
    """1.4826 x median |r|: the scale of residuals about zero, as IRLS needs.

    Parameters
    ----------
    residuals : (N,) float
        Residuals of a fit (mm); N = 0 gives 0.

    Returns
    -------
    float
        The scale, in the residuals' unit.
    """
    return float(1.4826 * median(np.abs(residuals))) if residuals.size else 0.0


def tukey_weights(residuals: np.ndarray, c: float) -> np.ndarray:
    """Tukey's biweight ``(1 - (r / c)^2)^2`` of residuals, 0 where ``|r| >= c``.

    Parameters
    ----------
    residuals : (N,) float
        Residuals (mm).
    c : float
        Cut-off in the residuals' unit (the Tukey constant times the robust scale).

    Returns
    -------
    (N,) float64
        Weights in [0, 1].
    """
    u = residuals / c
    w = (1.0 - u * u) ** 2
    w[np.abs(u) >= 1.0] = 0.0
    return w
