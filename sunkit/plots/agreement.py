"""Interactive agreement figures (plotly): the paper's Figs. 10-13 and the usual companions.

Each function draws one figure and returns a ``plotly.graph_objects.Figure``; nothing is shown or
written. Inputs are 1-D arrays of equal length N (plant IDs, measured and predicted values in mm),
e.g. the columns of one trait of :func:`sunkit.stats.pairs_table`. Pairs with a NaN are left out of a
figure (a failed plant has nothing to plot) and the title says how many were left out.

Sign conventions (as :mod:`sunkit.stats`): ``residual = measured - predicted`` (positive = the method
under-estimates), ``difference = predicted - measured`` in the Bland–Altman plot.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence

import numpy as np
import plotly.graph_objects as go

from sunkit.errors import ValidationError
from sunkit.stats.agreement import agreement_metrics, bland_altman

__all__ = [
    "RESIDUALS_CAMERA",
    "order_intervals",
    "MEASURED_COLOR",
    "PREDICTED_COLOR",
    "POSITIVE_COLOR",
    "NEGATIVE_COLOR",
    "plot_along_id",
    "plot_residuals_3d",
    "plot_predicted_vs_measured",
    "plot_bland_altman",
    "plot_interval_errors",
]

MEASURED_COLOR = "#1f77b4"  # blue, as the paper
PREDICTED_COLOR = "#ff7f0e"  # orange
POSITIVE_COLOR = "#d62728"  # red: residual > 0, under-estimation
NEGATIVE_COLOR = "#1f4fd6"  # blue: residual < 0, over-estimation
ZERO_COLOR = "#7f7f7f"  # grey: residual == 0 and the zero plane
TEMPLATE = "plotly_white"
#: the 3-D residual scatter's start view: across the x = y diagonal (where predicted and measured
#: agree), so that plants of different sizes spread left to right and residuals up and down
RESIDUALS_CAMERA = {"eye": {"x": 1.5, "y": -1.5, "z": 0.85}, "up": {"x": 0.0, "y": 0.0, "z": 1.0},
                    "center": {"x": 0.0, "y": 0.0, "z": -0.2}}
_BOUND = re.compile(r"\s*(<=|>=|<|>|\u2264|\u2265)\s*(-?\d+(?:\.\d+)?)\s*(?:mm)?\s*")
_SPAN = re.compile(r"\s*(-?\d+(?:\.\d+)?)\s*[-\u2013]\s*(-?\d+(?:\.\d+)?)\s*(?:mm)?\s*")


def _interval_bounds(label: str) -> tuple[float, float] | None:
    """``(low, high)`` mm of an interval label such as ``<170``, ``170-220`` or ``>220``; None otherwise."""
    m = _BOUND.fullmatch(label)
    if m:
        v = float(m.group(2))
        return (-math.inf, v) if m.group(1) in ("<", "<=", "\u2264") else (v, math.inf)
    m = _SPAN.fullmatch(label)
    return (float(m.group(1)), float(m.group(2))) if m else None


def order_intervals(labels: Iterable[str]) -> list[str]:
    """Interval labels in size order: ``["<170", "170-220", ">220"]``, never alphabetical.

    Parameters
    ----------
    labels : iterable of str
        Labels as :mod:`sunkit.stats.intervals` writes them (``<a``, ``a-b``, ``>b``, in mm), with
        repeats; blank labels are dropped.

    Returns
    -------
    list of str
        Each label once: those with numeric bounds by (lower, upper) bound, then any other label in
        order of first appearance.
    """
    seen = [lab for lab in dict.fromkeys(str(x) for x in labels) if lab and lab != "nan"]
    sized = sorted((b, lab) for lab in seen if (b := _interval_bounds(lab)) is not None)
    return [lab for _, lab in sized] + [lab for lab in seen if _interval_bounds(lab) is None]


def _triple(plant_ids, measured_mm, predicted_mm) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    ids = np.asarray(plant_ids, dtype=object).astype(str)
    m = np.asarray(measured_mm, dtype=np.float64)
    p = np.asarray(predicted_mm, dtype=np.float64)
    if not (ids.ndim == m.ndim == p.ndim == 1) or not (ids.shape == m.shape == p.shape):
        raise ValidationError(
            "plant_ids, measured_mm, predicted_mm: expected 1-D arrays of one length, got shapes "
            f"{ids.shape}, {m.shape}, {p.shape}"
        )
    keep = np.isfinite(m) & np.isfinite(p)
    return ids[keep], m[keep], p[keep], int((~keep).sum())


def _title(text: str, n_dropped: int) -> str:
    return text if n_dropped == 0 else f"{text} ({n_dropped} plant(s) without a value left out)"


def _pad_range(lo: float, hi: float, frac: float = 0.05) -> list[float]:
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return [0.0, 1.0]
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    return [lo - frac * span, hi + frac * span]


def plot_along_id(
    plant_ids,
    measured_mm,
    predicted_mm,
    *,
    trait: str = "diameter",
    title: str | None = None,
    shared_range: bool = True,
) -> go.Figure:
    """Measured and predicted values along the plant ID, on two y-axes (the paper's Figs. 10 and 12).

    Parameters
    ----------
    plant_ids : array_like, shape (N,)
        Plant IDs; the x axis follows their order.
    measured_mm, predicted_mm : array_like, shape (N,), float
        Reference (blue, solid, left axis, drawn on top) and predicted (orange, dotted with open
        diamonds, right axis) values in mm.
    trait : str, keyword-only
        Name for the axis titles.
    title : str, optional, keyword-only
    shared_range : bool, keyword-only
        Give both y-axes the same range (default), so that a gap between the curves is a real error
        and not an artefact of two scalings.

    Returns
    -------
    plotly.graph_objects.Figure
        Two traces, ``predicted`` (``yaxis``, on the right) then ``measured`` (``yaxis2``, on the left,
        overlaying the first so that its line is drawn above); hover shows the plant ID.
    """
    ids, m, p, dropped = _triple(plant_ids, measured_mm, predicted_mm)
    fig = go.Figure()
    hover = "plant %{x}<br>%{fullData.name}: %{y:.2f} mm<extra></extra>"
    # plotly draws an overlaying axis's traces above the base axis's: the prediction sits on the
    # base axis (right), the measured values on the overlaying one (left), so they stay visible
    fig.add_trace(go.Scatter(
        x=ids, y=p, name="predicted", mode="lines+markers", yaxis="y",
        line={"color": PREDICTED_COLOR, "width": 4, "dash": "dot"},
        marker={"color": PREDICTED_COLOR, "size": 11, "symbol": "diamond-open", "line": {"width": 2}},
        hovertemplate=hover,
    ))
    fig.add_trace(go.Scatter(
        x=ids, y=m, name="measured", mode="lines+markers", yaxis="y2",
        line={"color": MEASURED_COLOR, "width": 2}, marker={"color": MEASURED_COLOR, "size": 6, "symbol": "circle"},
        hovertemplate=hover,
    ))
    fig.update_layout(
        xaxis={"title": {"text": "plant ID"}, "type": "category", "domain": [0.0, 1.0]},
        yaxis={"title": {"text": f"predicted {trait} (mm)"}, "color": PREDICTED_COLOR, "side": "right",
               "showgrid": False},
        yaxis2={"title": {"text": f"measured {trait} (mm)"}, "color": MEASURED_COLOR, "side": "left",
                "overlaying": "y", "anchor": "x"},
    )
    if shared_range and m.size:
        rng = _pad_range(float(min(m.min(), p.min())), float(max(m.max(), p.max())))
        fig.update_layout(yaxis={"range": rng}, yaxis2={"range": rng})
    fig.update_layout(
        title=_title(title or f"{trait}: measured and predicted per plant", dropped),
        template=TEMPLATE, hovermode="x unified", legend={"orientation": "h", "y": 1.1, "traceorder": "reversed"},
        height=450,
    )
    return fig


def plot_residuals_3d(
    plant_ids,
    measured_mm,
    predicted_mm,
    *,
    trait: str = "diameter",
    title: str | None = None,
    stems: bool = True,
    marker_size: float = 6.0,
) -> go.Figure:
    """3-D residual scatter: x predicted, y measured, z residual (the paper's Figs. 11 and 13).

    ``residual = measured - predicted``. Red spheres are positive residuals (the method
    under-estimates), blue spheres negative ones, grey exact zeros; a grey plane marks z = 0. The
    view starts across the x = y diagonal (:data:`RESIDUALS_CAMERA`), so that the spheres spread by
    size instead of stacking on one line.

    Parameters
    ----------
    plant_ids : array_like, shape (N,)
    measured_mm, predicted_mm : array_like, shape (N,), float (mm)
    trait : str, keyword-only
    title : str, optional, keyword-only
    stems : bool, keyword-only
        Draw a thin vertical line from the zero plane to each sphere.
    marker_size : float, keyword-only

    Returns
    -------
    plotly.graph_objects.Figure
        Traces: ``zero plane`` (Surface), optional ``stems``, then ``residual > 0 (under-estimate)``,
        ``residual < 0 (over-estimate)`` and, if any, ``residual = 0``; hover shows the plant ID,
        predicted, measured and residual.
    """
    ids, m, p, dropped = _triple(plant_ids, measured_mm, predicted_mm)
    r = m - p
    fig = go.Figure()
    if m.size:
        xr = _pad_range(float(p.min()), float(p.max()))
        yr = _pad_range(float(m.min()), float(m.max()))
    else:
        xr = yr = [0.0, 1.0]
    fig.add_trace(
        go.Surface(
            x=np.array(xr), y=np.array(yr), z=np.zeros((2, 2)), name="zero plane",
            colorscale=[[0, ZERO_COLOR], [1, ZERO_COLOR]], showscale=False, opacity=0.35,
            hoverinfo="skip", showlegend=True,
        )
    )
    if stems and m.size:
        xs = np.column_stack([p, p, np.full_like(p, np.nan)]).ravel()
        ys = np.column_stack([m, m, np.full_like(m, np.nan)]).ravel()
        zs = np.column_stack([np.zeros_like(r), r, np.full_like(r, np.nan)]).ravel()
        fig.add_trace(go.Scatter3d(x=xs, y=ys, z=zs, mode="lines", name="stems",
                                   line={"color": "rgba(90,90,90,0.5)", "width": 2}, hoverinfo="skip",
                                   showlegend=False))
    hover = (
        "plant %{customdata}<br>predicted %{x:.2f} mm<br>measured %{y:.2f} mm"
        "<br>residual %{z:+.2f} mm<extra></extra>"
    )
    groups = [
        ("residual > 0 (under-estimate)", r > 0, POSITIVE_COLOR),
        ("residual < 0 (over-estimate)", r < 0, NEGATIVE_COLOR),
        ("residual = 0", r == 0, ZERO_COLOR),
    ]
    for name, sel, color in groups:
        if name == "residual = 0" and not sel.any():
            continue
        fig.add_trace(
            go.Scatter3d(
                x=p[sel], y=m[sel], z=r[sel], mode="markers", name=name, customdata=ids[sel],
                marker={"size": marker_size, "color": color, "opacity": 0.95,
                        "line": {"width": 0.5, "color": "white"}},
                hovertemplate=hover,
            )
        )
    fig.update_layout(
        title=_title(title or f"{trait}: residuals (measured - predicted)", dropped),
        template=TEMPLATE,
        scene={
            "xaxis": {"title": {"text": f"predicted {trait} (mm)"}},
            "yaxis": {"title": {"text": f"measured {trait} (mm)"}},
            "zaxis": {"title": {"text": "residual (mm)"}},
            "aspectmode": "cube",
            "camera": RESIDUALS_CAMERA,
            "domain": {"x": [0.0, 1.0], "y": [0.0, 0.92]},
        },
        legend={"orientation": "h", "x": 0.0, "y": 0.98, "yanchor": "top"},
        height=600,
        margin={"l": 10, "r": 10, "b": 10, "t": 50},
    )
    return fig


def plot_predicted_vs_measured(
    plant_ids,
    measured_mm,
    predicted_mm,
    *,
    trait: str = "diameter",
    intervals: Sequence[str] | None = None,
    title: str | None = None,
) -> go.Figure:
    """Predicted against measured with the 1:1 line and the agreement numbers in the title.

    Parameters
    ----------
    plant_ids : array_like, shape (N,)
    measured_mm, predicted_mm : array_like, shape (N,), float (mm)
    trait : str, keyword-only
    intervals : array_like of str, shape (N,), optional, keyword-only
        Interval label per plant; one colour (trace) per interval, in size order
        (:func:`order_intervals`).
    title : str, optional, keyword-only

    Returns
    -------
    plotly.graph_objects.Figure
        Traces: one scatter per interval (or ``plants``), then ``1:1``. Both axes span the data
        with a 5 % margin at one scale (the plot area, not the ranges, is made square).
    """
    ids, m, p, dropped = _triple(plant_ids, measured_mm, predicted_mm)
    keep = np.isfinite(np.asarray(measured_mm, dtype=np.float64)) & np.isfinite(
        np.asarray(predicted_mm, dtype=np.float64)
    )
    if intervals is None:
        labels = np.full(ids.shape, "plants", dtype=object)
    else:
        labels_all = np.asarray(intervals, dtype=object).astype(str)
        if labels_all.shape != keep.shape:
            raise ValidationError(f"intervals: expected shape {keep.shape}, got {labels_all.shape}")
        labels = labels_all[keep]
    stats = agreement_metrics(m, p)
    fig = go.Figure()
    for lab in order_intervals(labels.tolist()) + ([""] if (labels == "").any() else []):
        sel = labels == lab
        fig.add_trace(go.Scatter(
            x=m[sel], y=p[sel], mode="markers", name=lab or "no interval", customdata=ids[sel],
            marker={"size": 8, "opacity": 0.85},
            hovertemplate="plant %{customdata}<br>measured %{x:.2f} mm<br>predicted %{y:.2f} mm<extra></extra>",
        ))
    lo, hi = (float(min(m.min(), p.min())), float(max(m.max(), p.max()))) if m.size else (0.0, 1.0)
    rng = _pad_range(lo, hi)
    fig.add_trace(go.Scatter(x=rng, y=rng, mode="lines", name="1:1",
                             line={"color": "black", "dash": "dash", "width": 1}, hoverinfo="skip"))
    head = title or f"{trait}: predicted vs measured"
    sub = (f"n={stats['n']}  R²={stats['r2']:.3f}  MAE={stats['mae']:.2f} mm  "
           f"RMSE={stats['rmse']:.2f} mm  bias={stats['bias']:+.2f} mm")
    fig.update_layout(
        title={"text": f"{_title(head, dropped)}<br><sup>{sub}</sup>"}, template=TEMPLATE,
        # one scale on both axes; the plot area shrinks to a square ("domain"), the ranges stay the data's
        xaxis={"title": {"text": f"measured {trait} (mm)"}, "range": rng, "constrain": "domain"},
        yaxis={"title": {"text": f"predicted {trait} (mm)"}, "range": rng, "scaleanchor": "x", "scaleratio": 1,
               "constrain": "domain"},
        height=560,
    )
    return fig


def plot_bland_altman(
    plant_ids,
    measured_mm,
    predicted_mm,
    *,
    trait: str = "diameter",
    title: str | None = None,
) -> go.Figure:
    """Bland–Altman plot: difference ``predicted - measured`` against the pair mean, with bias and 95 % LoA.

    Parameters
    ----------
    plant_ids : array_like, shape (N,)
    measured_mm, predicted_mm : array_like, shape (N,), float (mm)
    trait : str, keyword-only
    title : str, optional, keyword-only

    Returns
    -------
    plotly.graph_objects.Figure
        One scatter trace ``plants``; bias and limits of agreement as horizontal lines
        (``layout.shapes``) with annotations giving their values.
    """
    ids, m, p, dropped = _triple(plant_ids, measured_mm, predicted_mm)
    ba = bland_altman(m, p)
    mean = (m + p) / 2.0
    diff = p - m
    fig = go.Figure(go.Scatter(
        x=mean, y=diff, mode="markers", name="plants", customdata=ids,
        marker={"size": 8, "color": MEASURED_COLOR, "opacity": 0.85},
        hovertemplate="plant %{customdata}<br>mean %{x:.2f} mm<br>difference %{y:+.2f} mm<extra></extra>",
    ))
    for value, name, dash in ((ba.bias_mm, "bias", "solid"), (ba.loa_low_mm, "-1.96 SD", "dash"),
                              (ba.loa_high_mm, "+1.96 SD", "dash")):
        if np.isfinite(value):
            fig.add_hline(y=value, line={"color": "black" if name == "bias" else ZERO_COLOR, "dash": dash},
                          annotation_text=f"{name} {value:+.2f} mm", annotation_position="top right")
    fig.add_hline(y=0.0, line={"color": ZERO_COLOR, "width": 0.5})
    fig.update_layout(
        title=_title(title or f"{trait}: Bland–Altman (n={ba.n})", dropped), template=TEMPLATE,
        xaxis={"title": {"text": f"mean of measured and predicted {trait} (mm)"}},
        yaxis={"title": {"text": "predicted - measured (mm)"}},
        showlegend=False, height=450,
    )
    return fig


def plot_interval_errors(
    plant_ids,
    errors_mm,
    intervals,
    *,
    trait: str = "diameter",
    order: Sequence[str] | None = None,
    title: str | None = None,
) -> go.Figure:
    """Error ``predicted - measured`` per size interval: box plots with every plant shown.

    Parameters
    ----------
    plant_ids : array_like, shape (N,)
    errors_mm : array_like, shape (N,), float (mm)
        Signed errors (``pairs_table``'s ``error_mm``); NaN are left out.
    intervals : array_like of str, shape (N,)
        Interval label per plant (``pairs_table``'s ``interval``).
    trait : str, keyword-only
    order : sequence of str, optional, keyword-only
        Interval order on the x axis (default: size order, :func:`order_intervals`); intervals
        without plants still get a (empty) slot when listed here.
    title : str, optional, keyword-only

    Returns
    -------
    plotly.graph_objects.Figure
        One Box trace per interval, named by the interval label.
    """
    ids = np.asarray(plant_ids, dtype=object).astype(str)
    e = np.asarray(errors_mm, dtype=np.float64)
    labs = np.asarray(intervals, dtype=object).astype(str)
    if not (ids.shape == e.shape == labs.shape) or e.ndim != 1:
        raise ValidationError(
            f"plant_ids, errors_mm, intervals: expected 1-D arrays of one length, got {ids.shape}, {e.shape}, {labs.shape}"
        )
    keep = np.isfinite(e)
    dropped = int((~keep).sum())
    ids, e, labs = ids[keep], e[keep], labs[keep]
    order = list(order) if order is not None else order_intervals(labs.tolist())
    fig = go.Figure()
    for lab in order:
        sel = labs == lab
        fig.add_trace(go.Box(
            y=e[sel], x=np.full(int(sel.sum()), lab), name=lab, customdata=ids[sel], boxpoints="all",
            jitter=0.4, pointpos=0.0, boxmean=True,
            hovertemplate="plant %{customdata}<br>error %{y:+.2f} mm<extra></extra>",
        ))
    fig.add_hline(y=0.0, line={"color": ZERO_COLOR, "dash": "dot"})
    fig.update_layout(
        title=_title(title or f"{trait}: error per size interval", dropped), template=TEMPLATE,
        xaxis={"title": {"text": f"{trait} interval (mm, by the measured value)"}, "type": "category",
               "categoryorder": "array", "categoryarray": order},
        yaxis={"title": {"text": "predicted - measured (mm)"}},
        showlegend=False, height=450,
    )
    return fig
