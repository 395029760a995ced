"""Each plant's value with its standard uncertainty, beside a reference: does the truth lie within ±2u?"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

from sunkit.plots.agreement import MEASURED_COLOR, PREDICTED_COLOR

__all__ = ["plot_uncertainty"]


def plot_uncertainty(
    plant_ids,
    predicted_mm,
    u_mm,
    reference_mm=None,
    *,
    trait: str = "diameter",
    k: float = 2.0,
    height_px: int = 480,
) -> go.Figure:
    """Predicted values with ±k·u error bars along the plant ID, and the reference on top.

    Parameters
    ----------
    plant_ids : array_like, shape (N,)
        Plant IDs; the x axis follows their order.
    predicted_mm, u_mm : array_like, shape (N,), float
        sunkit's values and their standard uncertainties (``diameter_u_mm``, ``thickness_u_mm``), mm;
        a NaN value is left out.
    reference_mm : array_like, shape (N,), float, optional
        The reference (calliper means or exact synthetic values), mm; drawn as markers, and the
        title gives the share of plants whose reference lies within ±k·u.
    trait : str, keyword-only
        Name for the titles.
    k : float, keyword-only
        Coverage factor of the bars (2: about a 95 % interval).
    height_px : int, keyword-only
        Figure height.

    Returns
    -------
    plotly.graph_objects.Figure
        Trace ``predicted ± k·u`` (and ``reference`` when given).
    """
    ids = np.asarray(plant_ids).astype(str)
    pred = np.asarray(predicted_mm, dtype=float)
    u = np.asarray(u_mm, dtype=float)
    if not (len(ids) == len(pred) == len(u)):
        raise ValueError(f"plot_uncertainty: {len(ids)} ids, {len(pred)} values and {len(u)} uncertainties")
    ok = np.isfinite(pred) & np.isfinite(u)
    fig = go.Figure()
    fig.add_trace(go.Scatter(
        x=ids[ok], y=pred[ok], mode="markers", name=f"predicted ± {k:g}u",
        marker={"color": PREDICTED_COLOR, "size": 7},
        error_y={"type": "data", "array": k * u[ok], "visible": True, "thickness": 1.2, "width": 3},
        hovertemplate="plant %{x}<br>%{y:.2f} mm ± %{error_y.array:.2f}<extra></extra>"))
    title = f"{trait.capitalize()}: sunkit's value ± {k:g}u along the plant ID"
    if reference_mm is not None:
        ref = np.asarray(reference_mm, dtype=float)
        if len(ref) != len(ids):
            raise ValueError(f"plot_uncertainty: {len(ref)} reference values for {len(ids)} plants")
        both = ok & np.isfinite(ref)
        fig.add_trace(go.Scatter(x=ids[both], y=ref[both], mode="markers", name="reference",
                                 marker={"color": MEASURED_COLOR, "symbol": "x", "size": 8},
                                 hovertemplate="plant %{x}<br>reference %{y:.2f} mm<extra></extra>"))
        inside = np.abs(pred[both] - ref[both]) <= k * u[both]
        if both.any():
            title += f"; reference within ± {k:g}u for {inside.mean():.0%} of {int(both.sum())} plants"
    fig.update_layout(title=title, height=height_px, xaxis_title="plant ID", yaxis_title=f"{trait} (mm)",
                      xaxis={"type": "category"}, margin={"l": 70, "r": 20, "t": 60, "b": 60})
    return fig
