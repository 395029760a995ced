"""Small-array numerics without numpy's per-call overhead.

The side-view axis search calls medians and quantiles hundreds of times per capture on arrays of
a few hundred to a few thousand values, where ``np.median`` / ``np.quantile`` spend about half
their time in argument handling. :func:`median` and :func:`quantile` give bit-identical results to
``np.median`` / ``np.quantile`` (``method="linear"``, numpy's interpolation formula included) on
finite 1-D input, in about half the time; :func:`cross3` is ``np.cross`` of two single 3-vectors
without its broadcasting machinery.
"""

from __future__ import annotations

import numpy as np

__all__ = ["cross3", "median", "quantile", "quantile_rows"]


def cross3(a, b) -> np.ndarray:
    """Cross product of two 3-vectors (much cheaper than ``np.cross`` for single vectors).

    Parameters
    ----------
    a, b : (3,) array_like
        The vectors (any unit).

    Returns
    -------
    (3,) float64
        ``a x b`` (right-handed).
    """
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def median(x: np.ndarray) -> float:
    """Median of a finite 1-D array (``np.median``); NaN for an empty one.

    Parameters
    ----------
    x : (N,) float

    Returns
    -------
    float
    """
    a = np.asarray(x, dtype=np.float64).ravel()
    n = a.size
    if n == 0:
        return float("nan")
    k = n // 2
    if n % 2:
        return float(np.partition(a, k)[k])
    p = np.partition(a, [k - 1, k])
    return float(np.mean(p[k - 1 : k + 1]))


def quantile(x: np.ndarray, q):
    """Quantile(s) of a finite 1-D array, ``np.quantile(x, q)`` with the default linear method.

    Parameters
    ----------
    x : (N,) float, N >= 1
    q : float or sequence of float in [0, 1]

    Returns
    -------
    float, or (len(q),) float64 for a sequence ``q``
    """
    a = np.asarray(x, dtype=np.float64).ravel()
    n = a.size
    if n == 0:
        raise ValueError("quantile of an empty array")
    qs = np.atleast_1d(np.asarray(q, dtype=np.float64))
    virt = qs * (n - 1)
    lo = np.floor(virt).astype(np.intp)
    lo = np.clip(lo, 0, n - 1)
    hi = np.minimum(lo + 1, n - 1)
    p = np.partition(a, np.unique(np.concatenate([lo, hi])))
    av, bv = p[lo], p[hi]
    t = virt - lo
    # numpy's _lerp: a + (b - a) t, computed from the nearer end for t >= 0.5
    d = bv - av
    out = np.where(t >= 0.5, bv - d * (1.0 - t), av + d * t)
    out = np.where(hi == lo, av, out)
    return float(out[0]) if np.ndim(q) == 0 else out


def quantile_rows(x: np.ndarray, q: float) -> np.ndarray:
    """One quantile of every row of a finite 2-D array, ``np.quantile(x, q, axis=-1)`` (linear).

    The side-view tilt search takes an envelope quantile of a few dozen rows (one per candidate
    tilt) of a few hundred to a few thousand values each; one row-wise partition at the two
    neighbouring order statistics replaces numpy's general path.

    Parameters
    ----------
    x : (R, N) float, N >= 1
    q : float in [0, 1]

    Returns
    -------
    (R,) float64
    """
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] == 0:
        raise ValueError(f"quantile_rows needs a non-empty 2-D array, got shape {a.shape}")
    n = a.shape[1]
    virt = float(q) * (n - 1)
    lo = min(max(int(np.floor(virt)), 0), n - 1)
    hi = min(lo + 1, n - 1)
    p = np.partition(a, [lo, hi] if hi != lo else lo, axis=1)
    av, bv = p[:, lo], p[:, hi]
    if hi == lo:
        return av.copy()
    t = virt - lo
    d = bv - av
    # numpy's _lerp, as in quantile()
    return bv - d * (1.0 - t) if t >= 0.5 else av + d * t
