"""Percentile bootstrap confidence intervals of agreement metrics, resampling plants (pairs).

All resamples are drawn at once as an index matrix of shape (n_boot, N) and every metric is evaluated
along its last axis, so 2000 resamples of 100 plants cost milliseconds. The same ``seed`` gives the
same interval.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from sunkit.errors import ValidationError
from sunkit.stats.agreement import METRICS, as_pairs

__all__ = ["ConfidenceInterval", "bootstrap_ci", "bootstrap_metrics"]


@dataclass(frozen=True)
class ConfidenceInterval:
    """A point estimate with its bootstrap interval.

    Attributes
    ----------
    metric : str
        Metric name (``"rmse"``) or the callable's ``__name__``.
    estimate : float
        The metric on the original pairs.
    low, high : float
        Percentile bounds; NaN when the metric is undefined on too many resamples or N < 2.
    level : float
        Coverage, e.g. 0.95.
    n_boot : int
        Number of resamples.
    seed : int or None
        Seed of the resampling generator.
    """

    metric: str
    estimate: float
    low: float
    high: float
    level: float
    n_boot: int
    seed: int | None

    def to_dict(self) -> dict:
        """One table row."""
        return asdict(self)


def _resolve(metric: str | Callable) -> tuple[str, Callable]:
    if callable(metric):
        return getattr(metric, "__name__", "metric"), metric
    if metric not in METRICS:
        raise ValidationError(f"metric: expected one of {sorted(METRICS)} or a callable, got {metric!r}")
    return metric, METRICS[metric]


def _boot_values(kernel: Callable, m: np.ndarray, p: np.ndarray, idx: np.ndarray) -> np.ndarray:
    try:
        vals = np.asarray(kernel(m[idx], p[idx]), dtype=np.float64)
        if vals.shape == (idx.shape[0],):
            return vals
    except (TypeError, ValueError):
        pass
    # a scalar-only callable: evaluate resample by resample
    return np.array([float(kernel(m[i], p[i])) for i in idx])


def bootstrap_metrics(
    measured,
    predicted,
    *,
    metrics: Sequence[str | Callable] = ("r2", "mae", "rmse", "bias"),
    n_boot: int = 2000,
    level: float = 0.95,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
) -> dict[str, ConfidenceInterval]:
    """Percentile bootstrap intervals of several metrics from the same resamples.

    Parameters
    ----------
    measured, predicted : array_like, shape (N,)
        Reference and predicted values (mm); pairs with a NaN are dropped.
    metrics : sequence of str or callable, keyword-only
        Names from :data:`sunkit.stats.agreement.METRICS` or callables ``f(measured, predicted)``
        (vectorised along the last axis or scalar).
    n_boot : int, keyword-only
        Number of resamples (>= 1).
    level : float, keyword-only
        Coverage in (0, 1).
    seed : int or None, keyword-only
        Seed of ``np.random.default_rng`` when ``rng`` is not given.
    rng : numpy.random.Generator, optional, keyword-only
        Generator to draw from (overrides ``seed``).

    Returns
    -------
    dict
        ``metric name -> ConfidenceInterval``.
    """
    if n_boot < 1:
        raise ValidationError(f"n_boot: expected >= 1, got {n_boot}")
    if not 0.0 < level < 1.0:
        raise ValidationError(f"level: expected a coverage in (0, 1), got {level}")
    m, p = as_pairs(measured, predicted)
    gen = rng if rng is not None else np.random.default_rng(seed)
    n = m.size
    idx = gen.integers(0, n, size=(n_boot, n)) if n else np.zeros((n_boot, 0), dtype=np.int64)
    alpha = (1.0 - level) / 2.0
    out: dict[str, ConfidenceInterval] = {}
    for metric in metrics:
        name, kernel = _resolve(metric)
        estimate = float(kernel(m, p)) if n else float("nan")
        low = high = float("nan")
        if n >= 2:
            vals = _boot_values(kernel, m, p, idx)
            finite = vals[np.isfinite(vals)]
            # undefined on more than the tail mass: no trustworthy interval
            if finite.size and (vals.size - finite.size) <= alpha * vals.size:
                low, high = (float(x) for x in np.quantile(finite, [alpha, 1.0 - alpha]))
        out[name] = ConfidenceInterval(
            metric=name, estimate=estimate, low=low, high=high, level=level, n_boot=n_boot,
            seed=seed if rng is None else None,
        )
    return out


def bootstrap_ci(
    measured,
    predicted,
    *,
    metric: str | Callable = "rmse",
    n_boot: int = 2000,
    level: float = 0.95,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
) -> ConfidenceInterval:
    """Percentile bootstrap interval of one metric; see :func:`bootstrap_metrics`.

    Examples
    --------
    >>> ci = bootstrap_ci([1.0, 2.0, 3.0, 4.0], [1.1, 1.9, 3.2, 3.9], metric="mae", n_boot=200, seed=1)
    >>> ci.low <= ci.estimate <= ci.high
    True
    """
    res = bootstrap_metrics(
        measured, predicted, metrics=[metric], n_boot=n_boot, level=level, seed=seed, rng=rng
    )
    return next(iter(res.values()))
