"""Which of the band's two boundaries carries a model's thickness error: the front curve (at the
disc margin) or the back curve (where the band meets the back of the head).

Usage::

    .venv/bin/python benchmarks/band_boundaries.py DATA SEGMENT LABEL_RUN [--limit N] [--out CSV]
        [--depth-back] [--image-step]

``DATA`` is a synthetic set (``samples.csv``, ``truth.csv``), ``SEGMENT`` a ``sunkit segment``
folder of its captures (the model's polygons, ``<plant>_side_color.txt``), ``LABEL_RUN`` a ``sunkit
measure --masks labels`` run of ``DATA`` (its ``geometry/`` gives each side view's head axis). Each
side view is measured twice with ``MeasureConfig.for_masks("model")``, from the label masks and
from the model's, both with the label run's head axis held fixed (as ``oracle_axis.py`` does), so
that the two boundary planes of both lie on one axis: their positions along it (mm, positive out of
the disc face) are compared plane by plane. Prints, over the side views where both give a
thickness, the mean and median shift of each plane (model minus labels) and the thickness MAPE of
each against truth (``benchmarks/segmentation.md``, "Which boundary the model misplaces").

``--depth-back`` also places the back plane from depth alone (:func:`depth_back_plane`: where the
surface behind the band leaves the band's cone) and prints the thickness MAPE of the front plane
to that back plane, for the label and the model masks: whether the back curve, which the models
place worst, can be read from the geometry instead. ``--image-step`` asks the same of the colour
image (:func:`back_curve_step`): whether the label masks' back curve lies on a grey-level edge.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from oracle_axis import fixed_axis_search, label_axes, side_views, view_pair_parser  # noqa: E402


def depth_back_plane(run, band, upper_mm: float, lower_mm: float, *, search_mm: float = 15.0,
                     bin_mm: float = 1.0, min_bin_points: int = 8) -> float:
    """The back plane's axial position (mm, in ``band``'s frame) where the head's surface leaves the
    band's cone, from depth alone: a C1 hinge fitted to the median radial residual per axial bin.

    The points are every depth pixel of the view's window outside the disc-surface mask, on the
    sectors that face the camera, within -25 to +4 mm of the cone radially and between 30 mm behind
    ``lower_mm`` and ``upper_mm`` axially. The hinge is zero in front of ``t_b`` and ``-c (t_b -
    t)^2`` behind it (``c >= 0`` by least squares, bin errors capped at 3 mm); ``t_b`` is searched
    within ``search_mm`` of ``lower_mm`` (the mask's own back plane), at least 5 mm behind
    ``upper_mm``. NaN when too few points or bins.

    Parameters
    ----------
    run : sunkit.measure.window.ViewWindow
    band : sunkit.cloud.Cylinder
        The fitted band surface (axis line, radius, slope).
    upper_mm, lower_mm : float
        The front and back planes the mask's outline gives, mm along ``band.axis`` from ``band.point``.
    search_mm, bin_mm : float, keyword-only
        Search half-range around ``lower_mm`` and the axial bin width, mm.
    min_bin_points : int, keyword-only
        Depth points a bin needs to count.

    Returns
    -------
    float
        The hinge's ``t_b``, mm along ``band.axis`` from ``band.point`` (NaN without a fit).
    """
    from sunkit.cloud.project import back_project
    from sunkit.measure.thickness import cylindrical_coordinates, visible_theta_max
    from sunkit.measure.window import SURFACE

    pts = back_project(run.depth, ~run.masks[SURFACE], run.intr)
    t, theta, rho, _ = cylindrical_coordinates(pts, band.point, band.axis)
    theta_max = visible_theta_max(band, limb_margin_deg=run.cfg.limb_margin_deg, sector_deg=run.cfg.sector_deg)
    res = rho - (band.radius_mm + band.slope * t)
    keep = (np.abs(theta) < theta_max) & (res > -25.0) & (res < 4.0) & (t > lower_mm - 30.0) & (t < upper_mm)
    t, res = t[keep], res[keep]
    if len(t) < 50:
        return float("nan")
    edges = np.arange(lower_mm - 30.0, upper_mm + bin_mm, bin_mm)
    idx = np.digitize(t, edges) - 1
    cen, med = [], []
    for k in range(len(edges) - 1):
        s = idx == k
        if np.count_nonzero(s) >= min_bin_points:
            cen.append(0.5 * (edges[k] + edges[k + 1]))
            med.append(float(np.median(res[s])))
    cen, med = np.asarray(cen), np.asarray(med)
    if len(cen) < 6:
        return float("nan")
    best_err, best_tb = np.inf, float("nan")
    for tb in np.arange(max(cen.min() + 2.0, lower_mm - search_mm), min(upper_mm - 5.0, lower_mm + search_mm), 0.25):
        below = cen < tb
        if np.count_nonzero(below) < 2:
            continue
        x = -((tb - cen[below]) ** 2)
        c = max(0.0, float(x @ med[below] / (x @ x)))
        f = np.zeros_like(med)
        f[below] = c * x
        err = float(np.sum(np.minimum((med - f) ** 2, 9.0)))
        if err < best_err:
            best_err, best_tb = err, float(tb)
    return best_tb


def back_curve_step(color: np.ndarray, geometry, intrinsics, *, reach_px: float = 8.0,
                    side_px: float = 3.0) -> tuple[float, float] | None:
    """Whether a side view's back curve is a grey-level edge in its colour image.

    For each outline point on the back boundary plane (within 2 mm of it), the grey profile
    (channel mean, Gaussian sigma 0.7 px) is sampled along the image direction of the head axis,
    ``reach_px`` either way. Returns the share of those points whose strongest rising step (grey
    growing towards the disc face) lies within 1 px of the point, and the median ratio of the grey
    ``side_px`` behind the curve to the grey ``side_px`` in front of it (the generator draws the back
    at 0.85 of the band's colour); None with fewer than 5 such points.

    Parameters
    ----------
    color : (H, W, 3) uint8
    geometry : sunkit.measure.geometry.MeasuredGeometry
        A side view's (camera frame, mm).
    intrinsics : sunkit.io.Intrinsics
        The colour image's pinhole camera.
    """
    from scipy.ndimage import gaussian_filter, map_coordinates

    from sunkit.plots.overlays import project_points

    bp = geometry.back_plane
    if bp is None:
        return None
    pts = geometry.outline_mm[geometry.on_model & (np.abs(bp.signed_distance(geometry.outline_mm)) < 2.0)]
    if len(pts) < 5:
        return None
    uv = project_points(pts, intrinsics)
    d = project_points(pts + 5.0 * bp.normal, intrinsics) - uv
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    s = np.arange(-reach_px, reach_px + 1e-9, 0.5)
    xs, ys = uv[:, :1] + s * d[:, :1], uv[:, 1:] + s * d[:, 1:]
    grey = gaussian_filter(color.astype(np.float64).mean(2), 0.7)
    prof = map_coordinates(grey, [ys.ravel(), xs.ravel()], order=1).reshape(xs.shape)
    at = s[np.argmax(np.gradient(prof, axis=1), axis=1)]
    behind, front = prof[:, np.searchsorted(s, -side_px)], prof[:, np.searchsorted(s, side_px)]
    return float(np.mean(np.abs(at) <= 1.0)), float(np.median(behind) / max(float(np.median(front)), 1e-6))


def main(argv: list[str] | None = None) -> int:
    ap = view_pair_parser(__doc__, "per-view planes and errors (CSV)")
    ap.add_argument("--depth-back", action="store_true", help="also the back plane from depth alone")
    ap.add_argument("--image-step", action="store_true", help="also whether the label back curve is a grey edge")
    ns = ap.parse_args(argv)

    import sunkit.measure.side as side
    from sunkit.errors import SunkitError
    from sunkit.io.capture import read_capture
    from sunkit.io.labels import rasterize_labels, read_labels
    from sunkit.measure import MeasureConfig, measure_view

    axes = label_axes(ns.label_run)
    truth, rows = side_views(ns.data, ns.limit)
    cfg = MeasureConfig.for_masks("model")
    own_search, own_thickness = side._search_band, side._band_thickness
    state: dict = {}
    oracle_search = fixed_axis_search(own_search, state)

    def recording_thickness(run, band, bnd, pts, tol):
        res = own_thickness(run, band, bnd, pts, tol)
        a = state["axis"]
        s = 1.0 if float(a @ band.axis) >= 0 else -1.0  # planes along the label axis, out of the disc face
        base = float(band.point @ a)
        state["planes"] = (base + s * res.upper_mm, base + s * res.lower_mm)
        if ns.depth_back:
            state["depth_back_mm"] = res.upper_mm - depth_back_plane(run, band, res.upper_mm, res.lower_mm)
        return res

    def planes(cap, polys):
        h, w = cap.depth.shape
        state["planes"], state["depth_back_mm"], state["geometry"] = None, float("nan"), None
        try:
            m = measure_view(cap, rasterize_labels(polys, h, w), view="side", config=cfg, polygons=polys)
        except SunkitError:
            return float("nan"), (float("nan"), float("nan")), float("nan")
        pl = state["planes"] or (float("nan"), float("nan"))
        state["geometry"] = m.geometry
        return m.thickness_mm, (max(pl), min(pl)), state["depth_back_mm"]

    res = []
    side._search_band, side._band_thickness = oracle_search, recording_thickness
    try:
        for _, row in rows.iterrows():
            pid = str(row["plant_id"])
            poly = ns.segment / f"{pid}_side_color.txt"
            lab = Path(row["labels"]) if isinstance(row.get("labels"), str) else None
            if pid not in axes or not poly.is_file() or lab is None or not lab.is_file():
                continue
            cap = read_capture(row["color"], row["depth"], row["intrinsics"])
            state["axis"] = axes[pid]
            th_l, (f_l, b_l), db_l = planes(cap, read_labels(lab))
            step = back_curve_step(cap.color, state["geometry"], cap.intrinsics) \
                if ns.image_step and state["geometry"] is not None else None
            th_m, (f_m, b_m), db_m = planes(cap, read_labels(poly))
            tr = float(truth.loc[pid])
            view = {"plant_id": pid, "truth_mm": tr, "labels_mm": th_l, "model_mm": th_m,
                    "front_shift_mm": f_m - f_l, "back_shift_mm": b_m - b_l,
                    "labels_pct": 100 * (th_l / tr - 1), "model_pct": 100 * (th_m / tr - 1)}
            if step is not None:
                view.update(labels_step_within_1px=step[0], labels_grey_ratio_behind=step[1])
            if ns.depth_back:
                view.update(labels_depth_back_pct=100 * (db_l / tr - 1), model_depth_back_pct=100 * (db_m / tr - 1))
            res.append(view)
    finally:
        side._search_band, side._band_thickness = own_search, own_thickness
    df = pd.DataFrame(res)
    if ns.out:
        df.to_csv(ns.out, index=False)
    both = df.dropna(subset=["labels_mm", "model_mm", "front_shift_mm", "back_shift_mm"]) if len(df) else df
    if len(both) == 0:
        print(json.dumps({"side_views": len(df), "with_both": 0}))
        return 1
    f, b = both["front_shift_mm"], both["back_shift_mm"]
    err = both["model_mm"] - both["labels_mm"]
    extra = {}
    if ns.depth_back:
        db = both.dropna(subset=["labels_depth_back_pct", "model_depth_back_pct"])
        extra = {"with_depth_back": len(db), **{f"thickness_mape_{k}{tail}": round(float(db[col].abs().mean()), 2)
                 for k in ("labels", "model") for tail, col in (("_mask_back", f"{k}_pct"), ("_depth_back", f"{k}_depth_back_pct"))}}
    if ns.image_step and "labels_step_within_1px" in both:
        st = both.dropna(subset=["labels_step_within_1px"])
        extra.update(with_image_step=len(st),
                     labels_back_on_strongest_step=round(float(st["labels_step_within_1px"].mean()), 3),
                     labels_grey_ratio_behind_quartiles=[round(float(q), 3) for q in
                                                          st["labels_grey_ratio_behind"].quantile([0.25, 0.5, 0.75])])
    print(json.dumps({
        "side_views": len(df), "with_both": len(both),
        "thickness_mape_labels": round(float(both["labels_pct"].abs().mean()), 2),
        "thickness_mape_model": round(float(both["model_pct"].abs().mean()), 2),
        "front_shift_mean_mm": round(float(f.mean()), 2), "front_shift_median_mm": round(float(f.median()), 2),
        "back_shift_mean_mm": round(float(b.mean()), 2), "back_shift_median_mm": round(float(b.median()), 2),
        "front_abs_median_mm": round(float(f.abs().median()), 2), "back_abs_median_mm": round(float(b.abs().median()), 2),
        "model_minus_labels_mean_mm": round(float(err.mean()), 2),
        "share_abs_error_front": round(float(f.abs().sum() / tot), 3) if (tot := f.abs().sum() + b.abs().sum()) > 0
        else None,
        **extra,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
