"""Agreement statistics: metrics, size intervals, bootstrap intervals and the tables of an evaluation.

Everything is in millimetres (MAPE in percent). Sign conventions: ``error = predicted - measured``
(``bias`` is its mean; positive = over-estimation) and ``residual = measured - predicted`` (positive =
under-estimation, as in the paper's residual figures). Imports neither torch nor plotting libraries.
The runner that writes an evaluation's files (``metrics.csv``, ``report.html``) is
:func:`sunkit.evaluation.evaluate_run`, above this package and :mod:`sunkit.report`.
"""

from sunkit.stats.agreement import (
    METRICS,
    BlandAltman,
    agreement_metrics,
    bias,
    bland_altman,
    ccc,
    mae,
    mape,
    r2,
    rmse,
)
from sunkit.stats.bootstrap import ConfidenceInterval, bootstrap_ci, bootstrap_metrics
from sunkit.stats.intervals import (
    DEFAULT_EDGES_MM,
    DEFAULT_INTERVALS,
    TRAITS,
    Interval,
    assign_intervals,
    make_intervals,
    parse_intervals,
    resolve_intervals,
)
from sunkit.stats.paper import PAPER_CM_TO_MM, compare_with_paper, paper_measurement_table
from sunkit.stats.tables import (
    CONTRACT_COLUMNS,
    interval_table,
    metrics_table,
    pairs_table,
    read_plants,
    residual_summary,
    view_table,
)
from sunkit.stats.uncertainty import uncertainty_coverage

__all__ = [
    "METRICS",
    "BlandAltman",
    "agreement_metrics",
    "bias",
    "bland_altman",
    "ccc",
    "mae",
    "mape",
    "r2",
    "rmse",
    "ConfidenceInterval",
    "bootstrap_ci",
    "bootstrap_metrics",
    "DEFAULT_EDGES_MM",
    "DEFAULT_INTERVALS",
    "TRAITS",
    "Interval",
    "assign_intervals",
    "make_intervals",
    "parse_intervals",
    "resolve_intervals",
    "PAPER_CM_TO_MM",
    "compare_with_paper",
    "paper_measurement_table",
    "CONTRACT_COLUMNS",
    "interval_table",
    "metrics_table",
    "pairs_table",
    "read_plants",
    "residual_summary",
    "view_table",
    "uncertainty_coverage",
]
