"""The ``report.html`` that ``sunkit measure`` writes: a measurement run without a reference.

It reuses the sections of :mod:`sunkit.report` (the evaluation's report): the run header, the
per-plant table and the capture thumbnails; agreement needs a reference (``sunkit evaluate``).
"""

from __future__ import annotations

import logging
from pathlib import Path

import pandas as pd

from sunkit.report import _plants_html, _qc_html, _run_html, render_report

__all__ = ["write_run_report"]

logger = logging.getLogger(__name__)


def write_run_report(run_dir, path=None, *, title: str | None = None) -> Path:
    """Write the ``report.html`` of a measurement run without a reference: what ``sunkit measure`` writes.

    The run header (masks, weights, settings; from ``provenance.json``), the per-plant table (values
    with their standard uncertainty, status, flags and withheld reasons) and thumbnails of the flagged
    or failed plants. Agreement needs a reference: ``sunkit evaluate`` writes that report.

    Parameters
    ----------
    run_dir : path
        The run's folder (``plants.csv``, ``provenance.json``, ``geometry/``).
    path : path, optional
        Output HTML file (default ``run_dir/report.html``).
    title : str, optional, keyword-only
        Page title (default names the run's folder).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    from sunkit.plots.qc import read_run_provenance
    from sunkit.stats import read_plants

    run = Path(run_dir)
    path = run / "report.html" if path is None else Path(path)
    plants = read_plants(run / "plants.csv")
    pairs = pd.DataFrame({c: pd.Series(dtype=float) for c in ("measured_mm", "predicted_mm", "error_mm")})
    pairs.insert(0, "trait", pd.Series(dtype=str))
    pairs.insert(0, "plant_id", pd.Series(dtype=str))
    sections = []
    prov = read_run_provenance(run)
    if prov is not None:
        sections.append(("The run", _run_html(prov, run), {}))
    n_ok = int((plants["status"].astype(str) == "ok").sum()) if "status" in plants else len(plants)
    intro = (f'<p class="note">{len(plants)} plants, {n_ok} with both views measured. No reference was given: '
             "to compare with calliper readings run <code>sunkit evaluate PLANTS_CSV MEASUREMENTS_CSV</code>.</p>")
    sections.append(("Plants", intro + _plants_html(plants, pairs), {}))
    qc = _qc_html(run, plants, pairs)
    if qc:
        sections.append(("Captures to look at first", qc, {}))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render_report(title=title or f"sunkit measurement: {run.name}", sections=sections), encoding="utf-8")
    logger.info("wrote %s", path)
    return path
