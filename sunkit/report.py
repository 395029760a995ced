"""A self-contained HTML report of an evaluation: tables and interactive figures.

plotly.js is embedded inline once (``include_plotlyjs=True`` on the first figure), so the file opens
from disk in any browser, without a server or network. Figure ``div`` ids are fixed, so the same
inputs give the same bytes.
"""

from __future__ import annotations

import html
import logging
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

import sunkit

__all__ = ["agreement_figures", "render_report", "write_report"]

logger = logging.getLogger(__name__)

_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 1200px;
       color: #222; padding: 0 1em; }
h1 { font-size: 1.6em; } h2 { font-size: 1.3em; margin-top: 2em; border-bottom: 1px solid #ddd; }
table.metrics { border-collapse: collapse; font-size: 0.9em; margin: 0.5em 0 1em; }
table.metrics th, table.metrics td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; }
table.metrics th { background: #f3f3f3; }
p.note { color: #555; font-size: 0.9em; }
div.fig { margin: 1em 0; }
"""


_CAPTIONS = {
    "along-id": "Measured (blue, left axis) and predicted (orange, right axis) per plant, both axes on one "
                "range (the paper's Figs. 10 and 12).",
    "residuals-3d": "x predicted, y measured, z residual = measured - predicted: red spheres above the grey "
                    "zero plane are under-estimates, blue ones over-estimates; hover for the plant ID (the "
                    "paper's Figs. 11 and 13).",
    "pred-vs-meas": "Predicted against measured, coloured by size interval; the dashed line is 1:1.",
    "bland-altman": "Difference predicted - measured against the pair mean, with the bias and the 95 % "
                    "limits of agreement (bias -/+ 1.96 SD).",
    "intervals": "Error predicted - measured per size interval (by the measured value); every plant is a "
                 "point, the dashed line in a box is its mean.",
}


def _fmt_table(df: pd.DataFrame) -> str:
    def fmt(x):
        if isinstance(x, float | np.floating):
            return "" if not np.isfinite(x) else f"{x:.4g}"
        return html.escape(str(x))

    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    body = "".join("<tr>" + "".join(f"<td>{fmt(v)}</td>" for v in row) + "</tr>" for row in df.itertuples(index=False))
    return f'<table class="metrics"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def agreement_figures(pairs: pd.DataFrame, *, prefix: str = "") -> dict:
    """The agreement figures of every trait in a pairs table.

    Parameters
    ----------
    pairs : DataFrame
        :func:`sunkit.stats.pairs_table` output.
    prefix : str, keyword-only
        Prefix of the figure keys (e.g. ``"truth-"``).

    Returns
    -------
    dict
        ``"<prefix><trait>-<kind>" -> plotly Figure`` with kinds ``along-id``, ``residuals-3d``,
        ``pred-vs-meas``, ``bland-altman``, ``intervals``, in trait order.
    """
    from sunkit import plots  # lazy: loads plotly

    figs = {}
    for trait in dict.fromkeys(pairs["trait"]):
        sub = pairs[pairs["trait"] == trait]
        ids, m, p = sub["plant_id"], sub["measured_mm"], sub["predicted_mm"]
        order = [lab for lab in dict.fromkeys(sub["interval"]) if lab]
        key = f"{prefix}{trait}"
        figs[f"{key}-along-id"] = plots.plot_along_id(ids, m, p, trait=trait)
        figs[f"{key}-residuals-3d"] = plots.plot_residuals_3d(ids, m, p, trait=trait)
        figs[f"{key}-pred-vs-meas"] = plots.plot_predicted_vs_measured(ids, m, p, trait=trait,
                                                                      intervals=sub["interval"])
        figs[f"{key}-bland-altman"] = plots.plot_bland_altman(ids, m, p, trait=trait)
        figs[f"{key}-intervals"] = plots.plot_interval_errors(ids, sub["error_mm"], sub["interval"],
                                                              trait=trait, order=order)
    return figs


def render_report(
    *,
    title: str,
    sections: list[tuple[str, str, Mapping]],
) -> str:
    """Render sections of (heading, HTML text, figures) into one self-contained HTML page.

    Parameters
    ----------
    title : str, keyword-only
        Page title (escaped).
    sections : list of (str, str, mapping), keyword-only
        Heading (escaped), an HTML fragment (trusted: tables and notes built by sunkit), and
        ``id -> plotly Figure`` or ``id -> (Figure, caption)`` (caption escaped). plotly.js is inlined
        with the first figure of the page.

    Returns
    -------
    str
        The HTML document.
    """
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f'<p class="note">sunkit {html.escape(sunkit.__version__)}. Lengths in mm, MAPE in %. '
        "error = predicted &minus; measured (bias is its mean: positive = over-estimate); "
        "residual = measured &minus; predicted (positive, red = under-estimate). "
        "A plant's size interval is decided by its measured value.</p>",
    ]
    first = True
    for heading, text, figs in sections:
        parts.append(f"<h2>{html.escape(heading)}</h2>")
        parts.append(text)
        for fid, item in figs.items():
            fig, caption = item if isinstance(item, tuple) else (item, "")
            if caption:
                parts.append(f'<p class="note">{html.escape(caption)}</p>')
            div = fig.to_html(full_html=False, include_plotlyjs=first, div_id=f"fig-{fid}",
                              config={"responsive": True, "displaylogo": False})
            parts.append(f'<div class="fig">{div}</div>')
            first = False
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_report(
    path,
    *,
    pairs: pd.DataFrame,
    metrics: pd.DataFrame,
    views: pd.DataFrame | None = None,
    truth_pairs: pd.DataFrame | None = None,
    truth_metrics: pd.DataFrame | None = None,
    title: str = "sunkit evaluation",
) -> Path:
    """Write ``report.html`` for an evaluation (see :func:`sunkit.evaluation.evaluate_run`).

    Parameters
    ----------
    path : path
        Output HTML file (parent folders created).
    pairs, metrics : DataFrame, keyword-only
        :func:`sunkit.stats.pairs_table` and :func:`sunkit.stats.metrics_table` against the manual
        reference.
    views : DataFrame, optional, keyword-only
        :func:`sunkit.stats.view_table` (front, side, fused diameter).
    truth_pairs, truth_metrics : DataFrame, optional, keyword-only
        The same against the exact synthetic values.
    title : str, keyword-only

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    missing = pairs[pairs[["measured_mm", "predicted_mm"]].isna().any(axis=1)]
    note = ""
    if len(missing):
        counts = missing.groupby("trait").size().to_dict()
        note = (f'<p class="note">Left out for a missing value (failed measurement or no reference): '
                f"{html.escape(', '.join(f'{k}: {v}' for k, v in counts.items()))}.</p>")
    sections = [("Agreement with the manual reference", _fmt_table(metrics) + note, {})]
    if views is not None and len(views):
        sections.append(("Diameter by view: front, side and fused", _fmt_table(views), {}))
    figs = agreement_figures(pairs)
    for trait in dict.fromkeys(pairs["trait"]):
        sections.append((f"{trait.capitalize()}: figures", "", {
            k: (v, _CAPTIONS.get(k[len(trait) + 1:], "")) for k, v in figs.items() if k.startswith(f"{trait}-")
        }))
    if truth_metrics is not None and truth_pairs is not None:
        sections.append(("Agreement with the exact synthetic values (truth.csv)", _fmt_table(truth_metrics),
                         {k: v for k, v in agreement_figures(truth_pairs, prefix="truth-").items()
                          if k.endswith("pred-vs-meas")}))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render_report(title=title, sections=sections), encoding="utf-8")
    logger.info("wrote %s", path)
    return path
