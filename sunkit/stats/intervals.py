"""Size intervals for per-range agreement tables (the paper's Tables 4-5).

An interval set is built from its inner edges, e.g. ``(170, 220)`` gives ``<170``, ``170-220`` and
``>220``. Edge rule: the outer intervals are strict (``v < 170``, ``v > 220``), a value on an edge goes
to the inner interval, and between two inner intervals an edge goes to the upper one. So with the
paper's edges a head of exactly 170 or 220 mm counts as ``170-220``, as the paper's labels read.

A plant's interval is decided by its *reference* (measured) value, not by the prediction.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from sunkit.errors import ValidationError

__all__ = [
    "Interval",
    "make_intervals",
    "resolve_intervals",
    "parse_intervals",
    "assign_intervals",
    "DEFAULT_EDGES_MM",
    "DEFAULT_INTERVALS",
    "TRAITS",
]

#: the traits sunkit measures, in report order
TRAITS = ("diameter", "thickness")


@dataclass(frozen=True)
class Interval:
    """One size range of a trait (mm).

    Attributes
    ----------
    label : str
        Name used in tables (``"170-220"``).
    low_mm, high_mm : float
        Bounds; ``-inf`` / ``inf`` for the open ends.
    closed_low, closed_high : bool
        Whether a value equal to the bound belongs to the interval.
    """

    label: str
    low_mm: float
    high_mm: float
    closed_low: bool = True
    closed_high: bool = False

    def __post_init__(self):
        if not self.low_mm < self.high_mm:
            raise ValidationError(
                f"interval {self.label!r}: expected low_mm < high_mm, got {self.low_mm} and {self.high_mm}"
            )

    def contains(self, values_mm) -> np.ndarray:
        """Boolean mask, shape of ``values_mm``, of values inside the interval (NaN is never inside)."""
        v = np.asarray(values_mm, dtype=np.float64)
        lo = v >= self.low_mm if self.closed_low else v > self.low_mm
        hi = v <= self.high_mm if self.closed_high else v < self.high_mm
        return lo & hi

    def to_dict(self) -> dict:
        """One table row."""
        return asdict(self)


def _fmt(x: float) -> str:
    return f"{x:g}"


def make_intervals(edges_mm: Sequence[float]) -> tuple[Interval, ...]:
    """Intervals from their inner edges.

    Parameters
    ----------
    edges_mm : sequence of float, length K >= 1, strictly increasing
        Inner edges (mm).

    Returns
    -------
    tuple of Interval, length K + 1
        ``<e1``, ``e1-e2``, ..., ``>eK`` with the module's edge rule.

    Examples
    --------
    >>> [iv.label for iv in make_intervals((170, 220))]
    ['<170', '170-220', '>220']
    """
    e = [float(x) for x in edges_mm]
    if len(e) == 0:
        raise ValidationError("interval edges: expected at least one edge, got none")
    if any(not math.isfinite(x) for x in e) or any(b <= a for a, b in zip(e, e[1:], strict=False)):
        raise ValidationError(f"interval edges: expected finite, strictly increasing values, got {e}")
    out = [Interval(f"<{_fmt(e[0])}", -math.inf, e[0], closed_low=False, closed_high=False)]
    for i, (a, b) in enumerate(zip(e, e[1:], strict=False)):
        last_inner = i == len(e) - 2
        out.append(Interval(f"{_fmt(a)}-{_fmt(b)}", a, b, closed_low=True, closed_high=last_inner))
    single = len(e) == 1  # with one edge, the edge value goes up and the label says so
    top = f">={_fmt(e[-1])}" if single else f">{_fmt(e[-1])}"
    out.append(Interval(top, e[-1], math.inf, closed_low=single, closed_high=False))
    return tuple(out)


#: the paper's interval edges read as centimetres, in mm (``data_manifests/CONTRACT.md``)
DEFAULT_EDGES_MM: dict[str, tuple[float, ...]] = {"diameter": (170.0, 220.0), "thickness": (28.0, 40.0)}

#: ``trait -> intervals`` for the default edges
DEFAULT_INTERVALS: dict[str, tuple[Interval, ...]] = {k: make_intervals(v) for k, v in DEFAULT_EDGES_MM.items()}


def resolve_intervals(intervals=None) -> dict[str, tuple[Interval, ...]]:
    """Normalise an interval specification to ``trait -> tuple[Interval, ...]``.

    Parameters
    ----------
    intervals : None or mapping
        ``None`` for the defaults; otherwise a mapping ``trait -> edges`` (a sequence of numbers) or
        ``trait -> sequence of Interval``. Traits left out keep their defaults; an empty sequence
        means no intervals (only the ``overall`` row) for that trait.

    Returns
    -------
    dict
        One entry per trait in :data:`TRAITS` plus any extra traits given.
    """
    out = dict(DEFAULT_INTERVALS)
    if intervals is None:
        return out
    if not isinstance(intervals, Mapping):
        raise ValidationError(
            f"intervals: expected a mapping trait -> edges, got {type(intervals).__name__}"
        )
    for trait, spec in intervals.items():
        items = list(spec)
        if not items:
            out[trait] = ()
        elif all(isinstance(x, Interval) for x in items):
            out[trait] = tuple(items)
        elif all(isinstance(x, int | float | np.integer | np.floating) for x in items):
            out[trait] = make_intervals(items)
        else:
            raise ValidationError(
                f"intervals[{trait!r}]: expected a sequence of numbers (edges, mm) or of Interval, got {items!r}"
            )
    return out


def parse_intervals(text: str) -> dict[str, tuple[Interval, ...]]:
    """Parse a command-line interval specification.

    Parameters
    ----------
    text : str
        ``trait=edge,edge[;trait=edge,...]`` in mm, e.g. ``"diameter=170,220;thickness=28,40"``;
        ``trait=`` with no edges means no intervals for that trait. Traits left out keep the defaults.

    Returns
    -------
    dict
        As :func:`resolve_intervals`.

    Examples
    --------
    >>> [iv.label for iv in parse_intervals("diameter=150,200")["diameter"]]
    ['<150', '150-200', '>200']
    """
    spec: dict[str, list[float]] = {}
    for part in filter(None, (p.strip() for p in str(text).split(";"))):
        trait, sep, edges = part.partition("=")
        if not sep or not trait.strip():
            raise ValidationError(f"intervals: expected 'trait=edge,edge', got {part!r}")
        try:
            spec[trait.strip()] = [float(x) for x in edges.split(",") if x.strip()]
        except ValueError:
            raise ValidationError(f"intervals: edges of {trait.strip()!r} must be numbers (mm), got {edges!r}") from None
    return resolve_intervals(spec)


def assign_intervals(values_mm, intervals: Sequence[Interval]) -> np.ndarray:
    """Label each value with the interval that holds it.

    Parameters
    ----------
    values_mm : array_like, shape (N,)
        Values (mm), typically the reference measurements.
    intervals : sequence of Interval

    Returns
    -------
    ndarray, shape (N,), object
        Interval labels; ``""`` where no interval holds the value (NaN, or a gap in custom intervals).

    Examples
    --------
    >>> assign_intervals([150.0, 170.0, 220.0, 230.0], make_intervals((170, 220))).tolist()
    ['<170', '170-220', '170-220', '>220']
    """
    v = np.asarray(values_mm, dtype=np.float64)
    labels = np.full(v.shape, "", dtype=object)
    for iv in intervals:
        hit = iv.contains(v) & (labels == "")
        labels[hit] = iv.label
    return labels
