"""A self-contained HTML report of an evaluation: the run, tables a person reads, pictures and figures.

The page holds, in order: what was run (masks source, weights and their SHA-256, the measurement
configuration, from the run's ``provenance.json``); the agreement tables with human column names
and rounded values; one row per plant with its numbers, standard uncertainties, flags and why a
number was withheld; thumbnails of the captures to look at first (the largest errors, or the
flagged plants) with the mask outlines and the measured geometry drawn on them; then the
interactive figures. plotly.js is embedded inline once (``include_plotlyjs=True`` on the first
figure) and the pictures are data URIs, so the file opens from disk in any browser, without a
server or network. Figure ``div`` ids are fixed, so the same inputs give the same bytes.
"""

from __future__ import annotations

import base64
import html
import logging
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

import sunkit

__all__ = ["FLAG_TEXT", "agreement_figures", "render_report", "write_report"]

logger = logging.getLogger(__name__)

_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 1200px;
       color: #222; padding: 0 1em; }
h1 { font-size: 1.6em; } h2 { font-size: 1.3em; margin-top: 2em; border-bottom: 1px solid #ddd; }
h3 { font-size: 1em; margin: 0 0 0.4em; }
div.scroll { overflow-x: auto; max-width: 100%; }
div.tall { max-height: 640px; overflow-y: auto; }
table.metrics { border-collapse: collapse; font-size: 0.9em; margin: 0.5em 0 1em; }
table.metrics th, table.metrics td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; vertical-align: top; }
table.metrics th { background: #f3f3f3; position: sticky; top: 0; }
table.metrics td.text, table.metrics th.text { text-align: left; }
table.metrics td.wrap { text-align: left; min-width: 12em; max-width: 22em; font-size: 0.92em; }
table.metrics tr.fail td { background: #fdeaea; } table.metrics tr.partial td { background: #fff6e0; }
span.ci { color: #777; font-size: 0.85em; white-space: nowrap; }
table.kv { border-collapse: collapse; font-size: 0.9em; } table.kv th { text-align: left; padding: 2px 12px 2px 0;
  vertical-align: top; color: #555; font-weight: 600; white-space: nowrap; } table.kv td { padding: 2px 0; }
details summary { cursor: pointer; color: #1f4fd6; }
p.note { color: #555; font-size: 0.9em; }
div.fig { margin: 1em 0; }
div.qc { display: flex; flex-wrap: wrap; gap: 14px; }
div.card { border: 1px solid #ddd; border-radius: 6px; padding: 8px; background: #fafafa; }
div.card figure { display: inline-block; margin: 0 6px 0 0; vertical-align: top; max-width: 270px; }
div.card img { display: block; max-width: 270px; height: auto; border: 1px solid #ccc; }
div.card figcaption { font-size: 0.8em; color: #555; }
"""

_CAPTIONS = {
    "along-id": "Measured (blue, solid, left axis, drawn on top) and predicted (orange, dotted with open diamonds, "
                "right axis) per plant, both axes on one range (the paper's Figs. 10 and 12).",
    "residuals-3d": "x predicted, y measured, z residual = measured - predicted: red spheres above the grey "
                    "zero plane are under-estimates, blue ones over-estimates; hover for the plant ID (the "
                    "paper's Figs. 11 and 13). Drag to rotate.",
    "pred-vs-meas": "Predicted against measured, coloured by size interval; the dashed line is 1:1 (both axes "
                    "at one scale).",
    "bland-altman": "Difference predicted - measured against the pair mean, with the bias and the 95 % "
                    "limits of agreement (bias -/+ 1.96 SD).",
    "intervals": "Error predicted - measured per size interval (by the measured value), smallest heads first; "
                 "every plant is a point, the dashed line in a box is its mean.",
}

FLAG_TEXT = {
    "too_few_points": "few depth points in the mask",
    "low_depth_fill": "much of the mask has no depth",
    "mask_touches_border": "the mask touches the image border (the head may be cut off)",
    "implausible_diameter": "diameter outside the plausible range",
    "implausible_thickness": "thickness outside the plausible range",
    "no_edge_visible": "no disc edge visible",
    "axis_from_band": "head axis found from the rim band alone",
    "disc_axis_sparse": "head axis from the disc face's scattered depth (seen at grazing incidence)",
    "band_axis_inconsistent": "the band's radius disagrees with its silhouette",
    "band_radius_from_silhouette": "band radius taken from the silhouette",
    "thickness_withheld_few_band_points": "too few band points to fix the head axis",
    "thickness_withheld_boundary_hidden": "one boundary of the band is hidden along the whole band",
    "stray_fragments_dropped": "stray mask fragments dropped",
    "outline_occluded": "part of the outline is hidden by something nearer (left out of the fit)",
    "front_outline_occluded": "the front outline is taken as hidden (its visible arc is short, or the side view "
                              "read larger): the side view's diameter is used",
    "outline_mostly_hidden": "too little of the disc outline is visible to fit it: the front view failed",
    "outline_circle_fit": "little of the outline is visible: a circle through the visible arc gave the diameter",
    "mask_depth_split": "part of the mask lay at another depth (a touching neighbour's head) and was removed",
    "views_disagree": ("the front and side diameters disagree far beyond their uncertainty: the front view's is "
                       "used unless its outline is partly hidden (an elongated ellipse), then the larger"),
    "target_ambiguous": "the image showed several heads and two were about as likely to be the plant measured",
    "target_rechosen": ("the first choice of head disagreed with the plant's other view; the runner-up, which "
                        "agrees with it, was measured instead"),
    "thickness_withheld_views_far_apart": "the views' diameters lie over half apart (one is another head): no thickness",
    "target_by_other_view": ("the image showed two heads about as likely to be the plant; the one whose diameter "
                             "alone agrees with the plant's other view was measured"),
    "edge_crops_median": "the side view was measured once per edge crop; the measurement of median thickness is shown",
    "zoom_crops_median": "the side view was measured once per zoom crop; the measurement of median thickness is shown",
    "band_outline_hidden_dropped": "band outline beside something nearer was left out of the band's boundary planes",
}
"""What each quality flag of ``views.csv`` / ``plants.csv`` means, in words (the report's glossary)."""

_TRAITS = ("diameter", "thickness")
_METRICS = (("n", "n", 0), ("r2", "R²", 3), ("mae", "MAE (mm)", 2), ("rmse", "RMSE (mm)", 2), ("bias", "Bias (mm)", 2),
            ("mape", "MAPE (%)", 2), ("ccc", "CCC", 3))
_SOURCES = {"front": "front view", "side": "side view", "fused": "fused (plant)"}
_N_QC = 6


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def _num(x, digits: int) -> str:
    if not _finite(x):
        return ""
    return f"{int(round(float(x)))}" if digits == 0 else f"{float(x):.{digits}f}"


def _table(head: str, rows: list[str]) -> str:
    return f'<div class="scroll"><table class="metrics"><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table></div>'


def _metric_cells(r: Mapping) -> str:
    cells = []
    for key, _, digits in _METRICS:
        text = _num(r.get(key), digits)
        lo, hi = r.get(f"{key}_ci_low"), r.get(f"{key}_ci_high")
        if text and _finite(lo) and _finite(hi):
            text += f'<br><span class="ci">[{_num(lo, digits)}, {_num(hi, digits)}]</span>'
        cells.append(f"<td>{text}</td>")
    lo, hi = r.get("loa_low"), r.get("loa_high")
    cells.append(f"<td>{_num(lo, 2)} to {_num(hi, 2)}</td>" if _finite(lo) and _finite(hi) else "<td></td>")
    return "".join(cells)


def _metric_head(first: str) -> str:
    names = "".join(f"<th>{html.escape(name)}</th>" for _, name, _ in _METRICS)
    return f"<tr>{first}{names}<th>95 % limits of agreement (mm)</th></tr>"


def _metrics_html(metrics: pd.DataFrame) -> str:
    """The metrics.csv table for people: one block per trait, CI under their value, LoA as a range."""
    rows = []
    for trait, sub in metrics.groupby("trait", sort=False):
        for i, r in enumerate(sub.to_dict("records")):
            lead = f'<td class="text" rowspan="{len(sub)}"><b>{html.escape(str(trait))}</b></td>' if i == 0 else ""
            label = "all plants" if r["interval"] == "overall" else str(r["interval"])
            rows.append(f'<tr>{lead}<td class="text">{html.escape(label)}</td>{_metric_cells(r)}</tr>')
    note = ('<p class="note">Brackets: 95 % bootstrap confidence interval. CCC: Lin\'s concordance correlation. '
            "Intervals by the measured (reference) value, mm.</p>")
    return _table(_metric_head('<th class="text">Trait</th><th class="text">Interval (mm)</th>'), rows) + note


def _views_html(views: pd.DataFrame) -> str:
    rows = [f'<tr><td class="text">{html.escape(_SOURCES.get(str(r["source"]), str(r["source"])))}</td>'
            f"{_metric_cells(r)}</tr>" for r in views.to_dict("records")]
    return _table(_metric_head('<th class="text">Diameter from</th>'), rows)


def _split_flags(text) -> list[str]:
    return [f for f in str(text).split(";") if f and f != "nan"] if isinstance(text, str) else []


def _flag_html(flag: str) -> str:
    view, _, code = flag.rpartition(":")
    words = code.replace("_", " ")
    tip = FLAG_TEXT.get(code, "")
    label = f"{view}: {words}" if view else words
    return f'<span title="{html.escape(tip)}">{html.escape(label)}</span>'


def _withheld(r: Mapping) -> list[str]:
    """Why a plant's blank traits are blank, one line per trait."""
    out = []
    for trait in _TRAITS:
        if f"{trait}_mm" not in r or _finite(r[f"{trait}_mm"]):
            continue
        codes = [f.rpartition(":")[2] for f in _split_flags(r.get("flags"))]
        why = [FLAG_TEXT[c] for c in codes if "withheld" in c and trait in c and c in FLAG_TEXT]
        error = str(r.get("error") or "")
        if not why and error and error != "nan":
            why = [error]
        out.append(f"{trait}: {'; '.join(why) or 'not measured'}")
    return out


def _plants_html(plants: pd.DataFrame, pairs: pd.DataFrame) -> str:
    """One row per plant: values with u, the reference and the error, status, flags, withheld reasons."""
    ref = {(r["plant_id"], r["trait"]): r for r in pairs.to_dict("records")}
    groups = "".join(f'<th colspan="4">{t.capitalize()}</th>' for t in _TRAITS)
    sub = "".join(f"<th>{t.capitalize()} (mm)</th><th>± u (mm)</th><th>Reference (mm)</th><th>Error (mm)</th>"
                  for t in _TRAITS)
    head = (f'<tr><th class="text" rowspan="2">Plant</th><th class="text" rowspan="2">Status</th>{groups}'
            f'<th class="text" rowspan="2">Flags</th><th class="text" rowspan="2">Withheld because</th></tr>'
            f"<tr>{sub}</tr>")
    rows = []
    for r in plants.to_dict("records"):
        pid = str(r["plant_id"])
        status = str(r.get("status", "ok") or "ok")
        cells = [f'<td class="text">{html.escape(pid)}</td><td class="text">{html.escape(status)}</td>']
        for t in _TRAITS:
            p = ref.get((pid, t), {})
            cells.append(f"<td>{_num(r.get(f'{t}_mm'), 2)}</td><td>{_num(r.get(f'{t}_u_mm'), 2)}</td>"
                         f"<td>{_num(p.get('measured_mm'), 2)}</td><td>{_num(p.get('error_mm'), 2)}</td>")
        flags = "<br>".join(_flag_html(f) for f in _split_flags(r.get("flags")))
        withheld = "<br>".join(html.escape(w) for w in _withheld(r))
        cells.append(f'<td class="wrap">{flags}</td><td class="wrap">{withheld}</td>')
        cls = {"failed": ' class="fail"', "partial": ' class="partial"'}.get(status, "")
        rows.append(f"<tr{cls}>{''.join(cells)}</tr>")
    note = ('<p class="note">± u: standard uncertainty (one standard deviation; ±2u is about a 95 % interval) of '
            "the geometry given the masks. Error = predicted &minus; reference. Hover a flag for its meaning.</p>")
    return f'<div class="tall">{_table(head, rows)}</div>' + note + _glossary(plants)


def _glossary(plants: pd.DataFrame) -> str:
    counts: dict[str, int] = {}
    for text in plants.get("flags", pd.Series(dtype=object)):
        for f in _split_flags(text):
            code = f.rpartition(":")[2]
            counts[code] = counts.get(code, 0) + 1
    if not counts:
        return '<p class="note">No plant carries a quality flag.</p>'
    items = "".join(f"<li><b>{html.escape(c.replace('_', ' '))}</b> ({n} plant{'s' if n > 1 else ''}): "
                    f"{html.escape(FLAG_TEXT.get(c, 'see data_manifests/CONTRACT.md'))}</li>"
                    for c, n in sorted(counts.items()))
    return f'<p class="note">Flags in this run:</p><ul class="note">{items}</ul>'


def _short(sha) -> str:
    return str(sha)[:12] if sha else "?"


def _predict_words(pc: Mapping) -> list[str]:
    """The predictor settings that matter to a reader, in words."""
    def word(v) -> str:
        if isinstance(v, bool):
            return "on" if v else "off"
        if v is None:
            return "none"
        if isinstance(v, list | tuple):
            return " / ".join(str(x) for x in v)
        return Path(str(v)).name if "/" in str(v) else str(v)

    names = (("edge_weights", "edge model"), ("refiner", "refiner"), ("backend", "backend"), ("flip_tta", "flip TTA"),
             ("zoom", "zoom"), ("mask_threshold", "mask thresholds"), ("conf", "confidence"))
    return [f"{label} {word(pc[k])}" for k, label in names if k in pc and not (k == "zoom" and pc[k] is None)]


def _run_html(prov: Mapping, run_dir: Path) -> str:
    """The run header: what was measured, with which masks, weights and settings."""
    params = prov.get("parameters") or {}
    kv = [("Run", f"<code>{html.escape(str(run_dir))}</code>, started {html.escape(str(prov.get('started_at')))}, "
                  f"finished {html.escape(str(prov.get('finished_at') or 'not (interrupted?)'))}")]
    if prov.get("command"):
        kv.append(("Command", f"<code>{html.escape(str(prov['command']))}</code>"))
    masks = str(params.get("masks") or "?")
    if masks == "model":
        w = prov.get("weights") or {}
        pc = params.get("predict_config") or {}
        text = (f"model: weights <code>{html.escape(Path(str(w.get('path') or params.get('weights') or '?')).name)}"
                f"</code> (sha256 {html.escape(_short(w.get('sha256')))}&hellip;)")
        masks_html = text + "; " + ", ".join(html.escape(x) for x in _predict_words(pc)) if pc else text
    elif masks == "labels":
        masks_html = "labels: the manifest's label polygons (oracle segmentation, or the output of sunkit segment)"
    else:
        masks_html = html.escape(masks)
    kv.append(("Masks", masks_html))
    cfg = params.get("measure_config") or {}
    keys = ("boundary", "surface", "diameter_method", "axis", "band_model", "thickness_method", "side_diameter_method")
    main = ", ".join(f"{k.replace('_', ' ')} {html.escape(str(cfg[k]))}" for k in keys if k in cfg)
    full = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(str(v))}</td></tr>" for k, v in sorted(cfg.items()))
    details = f"<details><summary>all {len(cfg)} settings</summary><table class='kv'>{full}</table></details>" if cfg else ""
    kv.append(("Measurement", f"{main}; fusion {html.escape(str(params.get('fuse', '?')))}{details}"))
    manifest = (prov.get("inputs") or {}).get("manifest") or {}
    for path, sha in (manifest.items() if isinstance(manifest, dict) else []):
        n = len((prov.get("inputs") or {}).get("captures") or {})
        kv.append(("Manifest", f"<code>{html.escape(str(path))}</code> (sha256 {html.escape(_short(sha))}&hellip;, "
                               f"{n} capture files)"))
    git = prov.get("git") or {}
    code = f"sunkit {html.escape(str(prov.get('sunkit_version', '?')))}"
    if git.get("revision"):
        code += f", git {html.escape(str(git['revision'])[:10])}" + (" with uncommitted changes" if git.get("dirty") else "")
    kv.append(("Code", code))
    rows = "".join(f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in kv)
    return f'<table class="kv">{rows}</table>'


def _qc_pick(plants: pd.DataFrame | None, pairs: pd.DataFrame) -> tuple[list[str], str]:
    """The plants to picture first: the largest relative errors, else the flagged or failed ones."""
    ok = pairs[np.isfinite(pairs["error_mm"].astype(float)) & (pairs["measured_mm"].astype(float) > 0)]
    if len(ok):
        rel = (ok["error_mm"].abs() / ok["measured_mm"]).groupby(ok["plant_id"], sort=False).max()
        ids = rel.sort_values(ascending=False, kind="stable").index[:_N_QC].tolist()
        return ids, (f"The {len(ids)} plants with the largest relative error (|predicted &minus; reference| / "
                     "reference, the larger of the two traits), largest first.")
    if plants is None:
        return [], ""
    blank = pd.Series("", index=plants.index)
    flagged = plants[(plants.get("flags", blank).fillna("").astype(str) != "")
                     | (plants.get("status", blank.replace("", "ok")).astype(str) != "ok")]
    ids = flagged["plant_id"].astype(str).tolist()[:_N_QC]
    return ids, f"No reference to rank errors by: the first {len(ids)} flagged or failed plants."


def _qc_html(run_dir: Path, plants: pd.DataFrame | None, pairs: pd.DataFrame) -> str:
    from sunkit.plots.overlays import png_bytes
    from sunkit.plots.qc import run_thumbnails

    ids, why = _qc_pick(plants, pairs)
    thumbs = run_thumbnails(run_dir, ids) if ids else {}
    if not any(thumbs.values()):
        return ""
    errs = {(r["plant_id"], r["trait"]): r for r in pairs.to_dict("records")}
    flags = {} if plants is None else dict(zip(plants["plant_id"].astype(str), plants.get("flags", ""), strict=False))
    notes = [v.note for views in thumbs.values() for v in views]
    common = max(set(notes), key=notes.count) if notes else ""
    cards = []
    for pid, views in thumbs.items():
        parts = []
        for t in _TRAITS:
            e = errs.get((pid, t), {})
            if _finite(e.get("error_mm")) and _finite(e.get("measured_mm")):
                parts.append(f"{t} {float(e['error_mm']):+.2f} mm ({100 * float(e['error_mm']) / float(e['measured_mm']):+.1f} %)")
        figs = []
        for v in views:
            img = (f'<img alt="{html.escape(pid)} {html.escape(v.view)}" src="data:image/png;base64,'
                   f'{base64.b64encode(png_bytes(v.image)).decode("ascii")}">' if v.image is not None else "")
            extra = f": {html.escape(v.note)}" if v.note != common else ""
            figs.append(f"<figure>{img}<figcaption><b>{html.escape(v.view)}</b> (row {v.row}){extra}</figcaption>"
                        "</figure>")
        flag_text = ", ".join(_flag_html(f) for f in _split_flags(flags.get(pid)))
        cards.append(f'<div class="card"><h3>{html.escape(pid)}: {html.escape("; ".join(parts) or "no error")}</h3>'
                     f"{''.join(figs)}" + (f'<p class="note">flags: {flag_text}</p>' if flag_text else "") + "</div>")
    legend = ("Disc surface outlined cyan, disc edge magenta; measured outline points green on the fitted model, "
              "orange off it (occlusion dents, petals); the fitted ellipse (front) or the band's two boundary "
              "circles (side) white.")
    shown = f" Unless a picture says otherwise: {html.escape(common)}." if common else ""
    return f'<p class="note">{why} {legend}{shown}</p><div class="qc">{"".join(cards)}</div>'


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
        ``pred-vs-meas``, ``bland-altman``, ``intervals`` (in size order), in trait order.
    """
    from sunkit import plots  # lazy: loads plotly

    figs = {}
    for trait in dict.fromkeys(pairs["trait"]):
        sub = pairs[pairs["trait"] == trait]
        ids, m, p = sub["plant_id"], sub["measured_mm"], sub["predicted_mm"]
        key = f"{prefix}{trait}"
        figs[f"{key}-along-id"] = plots.plot_along_id(ids, m, p, trait=trait)
        figs[f"{key}-residuals-3d"] = plots.plot_residuals_3d(ids, m, p, trait=trait)
        figs[f"{key}-pred-vs-meas"] = plots.plot_predicted_vs_measured(ids, m, p, trait=trait,
                                                                      intervals=sub["interval"])
        figs[f"{key}-bland-altman"] = plots.plot_bland_altman(ids, m, p, trait=trait)
        figs[f"{key}-intervals"] = plots.plot_interval_errors(ids, sub["error_mm"], sub["interval"], trait=trait)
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
    plants: pd.DataFrame | None = None,
    run_dir=None,
    title: str = "sunkit evaluation",
) -> Path:
    """Write ``report.html`` for an evaluation (see :func:`sunkit.evaluation.evaluate_run`).

    Parameters
    ----------
    path : path
        Output HTML file (parent folders created).
    pairs, metrics : DataFrame, keyword-only
        :func:`sunkit.stats.pairs_table` and :func:`sunkit.stats.metrics_table` against the manual
        reference (mm).
    views : DataFrame, optional, keyword-only
        :func:`sunkit.stats.view_table` (front, side, fused diameter).
    truth_pairs, truth_metrics : DataFrame, optional, keyword-only
        The same against the exact synthetic values.
    plants : DataFrame, optional, keyword-only
        The run's ``plants.csv`` (:func:`sunkit.stats.read_plants`): gives the per-plant table its
        uncertainties, status, flags and withheld reasons (without it the table is not written).
    run_dir : path, optional, keyword-only
        The measurement run's folder: its ``provenance.json`` gives the run header, its manifest and
        ``geometry/`` files the capture thumbnails (left out when they are missing).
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
    sections = []
    run = Path(run_dir) if run_dir is not None else None
    if run is not None:
        from sunkit.plots.qc import read_run_provenance

        prov = read_run_provenance(run)
        if prov is not None:
            sections.append(("The run", _run_html(prov, run), {}))
    sections.append(("Agreement with the manual reference", _metrics_html(metrics) + note, {}))
    if views is not None and len(views):
        sections.append(("Diameter by view: front, side and fused", _views_html(views), {}))
    if plants is not None and len(plants):
        sections.append(("Plants", _plants_html(plants, pairs), {}))
    if run is not None:
        qc = _qc_html(run, plants, pairs)
        if qc:
            sections.append(("Captures to look at first", qc, {}))
    figs = agreement_figures(pairs)
    for trait in dict.fromkeys(pairs["trait"]):
        sections.append((f"{trait.capitalize()}: figures", "", {
            k: (v, _CAPTIONS.get(k[len(trait) + 1:], "")) for k, v in figs.items() if k.startswith(f"{trait}-")
        }))
    if truth_metrics is not None and truth_pairs is not None:
        sections.append(("Agreement with the exact synthetic values (truth.csv)", _metrics_html(truth_metrics),
                         {k: v for k, v in agreement_figures(truth_pairs, prefix="truth-").items()
                          if k.endswith("pred-vs-meas")}))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render_report(title=title, sections=sections), encoding="utf-8")
    logger.info("wrote %s", path)
    return path

